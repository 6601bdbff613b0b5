#pragma once
/// @file memory.hpp
/// Large working buffers. Fresh memory costs a page fault per 4 KiB page on first touch; on
/// virtual machines that is several milliseconds per MiB, more than the computation that fills
/// the buffer. Buffers of several MiB are therefore advised to use transparent huge pages
/// (madvise(MADV_HUGEPAGE); a no-op where THP is disabled, harmless everywhere).
#include <cstddef>
#include <cstdint>
#include <new>
#include <utility>
#include <vector>

namespace slampost {

/// Advises the kernel to back [p, p + bytes) with transparent huge pages (only whole 2 MiB
/// pages inside the range; ignored for ranges under 4 MiB or where unsupported).
void advise_huge_pages(void* p, std::size_t bytes);

/// Throws OutOfMemory(bytes, "") (error.hpp): for what std::bad_alloc leaves unsaid.
[[noreturn]] void throw_out_of_memory(std::size_t bytes);

/// v.resize(n), with the new storage advised to use huge pages before it is first touched.
/// Throws OutOfMemory (with the size) when the storage cannot be allocated.
template <class T>
void resize_huge(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity()) {
    std::vector<T> fresh;
    if (n > fresh.max_size()) throw_out_of_memory(SIZE_MAX);  // beyond the address space
    try {
      fresh.reserve(n);
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(n * sizeof(T));
    }
    advise_huge_pages(fresh.data(), n * sizeof(T));
    fresh.insert(fresh.end(), std::make_move_iterator(v.begin()), std::make_move_iterator(v.end()));
    v.swap(fresh);
  }
  v.resize(n);
}

/// Storage for HugeAllocator: blocks of 1 MiB or more are aligned to 2 MiB, rounded up to whole
/// 2 MiB pages and advised to use huge pages (so none of their pages is a 4 KiB one); smaller
/// blocks come from malloc. Throws OutOfMemory (error.hpp) with the size.
void* allocate_huge(std::size_t bytes);
void deallocate_huge(void* p) noexcept;

/// An allocator for large working buffers that are written before they are read: every block
/// of 1 MiB or more is backed by whole huge pages, and elements are default-initialised (a
/// resize does not zero what the caller is about to overwrite).
template <class T>
struct HugeAllocator {
  using value_type = T;
  HugeAllocator() = default;
  template <class U>
  HugeAllocator(const HugeAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) { return static_cast<T*>(allocate_huge(n * sizeof(T))); }
  void deallocate(T* p, std::size_t) noexcept { deallocate_huge(p); }
  template <class U>
  void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
  template <class U>
  bool operator==(const HugeAllocator<U>&) const noexcept {
    return true;
  }
};

/// A vector for large working buffers (see HugeAllocator): resize leaves new elements
/// uninitialised for trivial types.
template <class T>
using huge_vector = std::vector<T, HugeAllocator<T>>;

}  // namespace slampost
