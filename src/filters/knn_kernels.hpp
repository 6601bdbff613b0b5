#pragma once
// Internal to src/filters: the branch-free kernels of the statistical filter's grid k-NN pass
// (knn_mean.cpp): candidate compaction, selection of the smallest squared distances and their
// square roots' sum in a fixed order.
#include <Eigen/Core>

#include <cstddef>
#include <cstdint>

namespace slampost::filters::detail {

/// Writes the indices j < n of the points (X, Y, Z)[j] whose float squared distance to q is at
/// most t, ascending, to out (which must have room for n + 3: the SIMD path stores 4 lanes at a
/// time); returns their count. NaNs are never below t.
std::size_t compact_within(const float* X, const float* Y, const float* Z, std::size_t n,
                           const Eigen::Vector3f& q, float t, std::uint32_t* out);

/// The sum of the square roots of a[0, n), in a fixed order: four lanes (a[j] goes to lane j % 4
/// of the blocks of four; a last pair to lanes 0 and 1; a last single value added at the end),
/// combined as ((l0 + l1) + (l2 + l3)). The same on every path (SSE2 or not) and thread count.
double sqrt_sum(const double* a, std::size_t n);

/// The n smallest of a[0, m) (0 < n <= m) moved to a[0, n); returns the n-th smallest.
double take_smallest(double* a, std::size_t m, std::size_t n);

}  // namespace slampost::filters::detail
