#include "slampost/core/parallel.hpp"

#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

#include <algorithm>

namespace slampost {

int Parallel::effective_threads() const {
  const int hw = std::max(1, tbb::info::default_concurrency());
  return threads <= 0 ? std::min(hw, kMaxThreads) : std::min(threads, kMaxThreads);
}

void Parallel::for_range(std::size_t n, std::size_t grain,
                         const std::function<void(std::size_t, std::size_t)>& body) const {
  if (n == 0) return;
  grain = std::max<std::size_t>(grain, 1);
  const int t = effective_threads();
  if (t == 1 || n <= grain) {
    body(0, n);
    return;
  }
  tbb::task_arena arena(t);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain),
                      [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
  });
}

void Parallel::invoke(const std::function<void()>& a, const std::function<void()>& b) const {
  if (effective_threads() == 1) {
    a();
    b();
    return;
  }
  tbb::task_arena arena(effective_threads());
  arena.execute([&] { tbb::parallel_invoke(a, b); });
}

}  // namespace slampost
