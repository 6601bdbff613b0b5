#pragma once
/// @file parallel.hpp
/// The parallel backend is passed explicitly to every parallel function (no global thread
/// settings). Results never depend on the number of threads.
#include <cstddef>
#include <functional>

namespace slampost {

struct Parallel {
  /// The most worker threads a run takes (`--threads`, Python's threads=): 100,000 crashed in
  /// oneTBB's arena; more threads than this only add stacks and per-thread buffers.
  static constexpr int kMaxThreads = 1024;
  /// Number of worker threads; 0 = all hardware threads; above kMaxThreads, kMaxThreads.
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
