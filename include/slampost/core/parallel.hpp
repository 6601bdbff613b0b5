#pragma once
/// @file parallel.hpp
/// The parallel backend is passed explicitly to every parallel function (no global thread
/// settings). Results never depend on the number of threads.
#include <cstddef>
#include <functional>

namespace slampost {

struct Parallel {
  /// Number of worker threads; 0 = all hardware threads.
  int threads = 0;

  /// Runs body(begin, end) over [0, n) in chunks of at least `grain` items, on at most
  /// `threads` threads (oneTBB task arena). Bodies must write only to their own chunk's outputs.
  void for_range(std::size_t n, std::size_t grain,
                 const std::function<void(std::size_t, std::size_t)>& body) const;

  /// Runs a() and b() concurrently (one after the other with one thread). Each may itself call
  /// for_range; they must not write to the same data.
  void invoke(const std::function<void()>& a, const std::function<void()>& b) const;

  /// Threads that for_range actually uses.
  int effective_threads() const;
};

}  // namespace slampost
