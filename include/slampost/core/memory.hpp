#pragma once
/// @file memory.hpp
/// Large working buffers. Fresh memory costs a page fault per 4 KiB page on first touch; on
/// virtual machines that is several milliseconds per MiB, more than the computation that fills
/// the buffer. Buffers of several MiB are therefore advised to use transparent huge pages
/// (madvise(MADV_HUGEPAGE); a no-op where THP is disabled, harmless everywhere).
#include <cstddef>
#include <vector>

namespace slampost {

/// Advises the kernel to back [p, p + bytes) with transparent huge pages (only whole 2 MiB
/// pages inside the range; ignored for ranges under 4 MiB or where unsupported).
void advise_huge_pages(void* p, std::size_t bytes);

/// v.resize(n), with the new storage advised to use huge pages before it is first touched.
template <class T>
void resize_huge(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity()) {
    std::vector<T> fresh;
    fresh.reserve(n);
    advise_huge_pages(fresh.data(), n * sizeof(T));
    fresh.insert(fresh.end(), std::make_move_iterator(v.begin()), std::make_move_iterator(v.end()));
    v.swap(fresh);
  }
  v.resize(n);
}

}  // namespace slampost
