// The branch-free kernels of the statistical filter's grid k-NN pass (knn_kernels.hpp).
#include "knn_kernels.hpp"

#include <algorithm>
#include <cmath>

#include "../search/lane_table.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace slampost::filters::detail {

namespace {

/// Rearranges a[0, m) so that a[k] is the (k+1)-th smallest value and a[0, k] hold the k+1
/// smallest (in an order that depends only on the input): a quickselect whose partitions are
/// branch-free (the comparisons are data-dependent coin flips that a branchy partition, as in
/// std::nth_element, mispredicts half the time). k < m; no NaNs.
void select_smallest(double* a, std::size_t m, std::size_t k) {
  std::size_t lo = 0, hi = m;
  // Median-of-3 quickselect can be driven quadratic by rare patterns: after more rounds than
  // a balanced run needs, finish with introselect (O(m log m) at worst).
  int rounds = 16;
  for (std::size_t r = m; r > 1; r >>= 1) rounds += 2;
  while (hi - lo > 12) {
    if (--rounds < 0) {
      std::nth_element(a + lo, a + k, a + hi);
      return;
    }
    // Median of three (branch-free min/max) as the pivot; it is an element of [lo, hi).
    const double x = a[lo], y = a[lo + (hi - lo) / 2], z = a[hi - 1];
    const double p = std::max(std::min(x, y), std::min(std::max(x, y), z));
    // Lomuto partition, branch-free: [lo, s) < p <= [s, i).
    std::size_t s = lo;
    for (std::size_t i = lo; i < hi; ++i) {
      const double v = a[i];
      a[i] = a[s];
      a[s] = v;
      s += v < p;
    }
    if (k < s) {
      hi = s;  // s < hi: p itself is not below p
    } else if (s > lo) {
      lo = s;
    } else {
      // p is the minimum of the range: split off the values equal to it.
      for (std::size_t i = lo; i < hi; ++i) {
        const double v = a[i];
        a[i] = a[s];
        a[s] = v;
        s += v <= p;
      }
      if (k < s) return;  // a[lo, s) all equal p, and a[k] is one of them
      lo = s;
    }
  }
  // Insertion sort of the last few.
  for (std::size_t i = lo + 1; i < hi; ++i) {
    const double v = a[i];
    std::size_t j = i;
    for (; j > lo && a[j - 1] > v; --j) a[j] = a[j - 1];
    a[j] = v;
  }
}

/// Sorts a[0, n) (n <= 16) into out[0, n) ascending by rank counting: each value's rank is the
/// number of smaller values plus the number of equal ones before it, so the ranks are a
/// permutation and out[rank] = value sorts without a data-dependent branch (an insertion sort
/// of a dozen random values mispredicts most of its comparisons).
void sort_small(const double* a, std::size_t n, double* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const double v = a[i];
    std::size_t r = 0;
    for (std::size_t j = 0; j < i; ++j) r += a[j] <= v;
    for (std::size_t j = i + 1; j < n; ++j) r += a[j] < v;
    out[r] = v;
  }
}

}  // namespace

/// Writes the indices j < n of the points (X, Y, Z)[j] whose float squared distance to q is at
/// most t, ascending, to out (which must have room for n + 3: the SIMD path stores 4 lanes at a
/// time); returns their count. NaNs are never below t.
std::size_t compact_within(const float* X, const float* Y, const float* Z, std::size_t n,
                           const Eigen::Vector3f& q, float t, std::uint32_t* out) {
  const float fx = q.x(), fy = q.y(), fz = q.z();
  std::size_t c = 0, j = 0;
#if defined(__SSE2__)
  const __m128 tv = _mm_set1_ps(t), qx = _mm_set1_ps(fx), qy = _mm_set1_ps(fy),
               qz = _mm_set1_ps(fz);
  for (; j + 4 <= n; j += 4) {
    const __m128 dx = _mm_sub_ps(qx, _mm_loadu_ps(X + j)), dy = _mm_sub_ps(qy, _mm_loadu_ps(Y + j)),
                 dz = _mm_sub_ps(qz, _mm_loadu_ps(Z + j));
    const __m128 d =
        _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
    const int mask = _mm_movemask_ps(_mm_cmple_ps(d, tv));
    c = search::detail::append_lanes(out, c, static_cast<std::uint32_t>(j), mask);
  }
#endif
  for (; j < n; ++j) {
    const float dx = fx - X[j], dy = fy - Y[j], dz = fz - Z[j];
    out[c] = static_cast<std::uint32_t>(j);
    c += dx * dx + dy * dy + dz * dz <= t;
  }
  return c;
}

/// The sum of the square roots of a[0, n), in a fixed order: four lanes (a[j] goes to lane j % 4
/// of the blocks of four; a last pair to lanes 0 and 1; a last single value added at the end),
/// combined as ((l0 + l1) + (l2 + l3)). The same on every path (SSE2 or not) and thread count.
double sqrt_sum(const double* a, std::size_t n) {
  std::size_t j = 0;
  double l0 = 0.0, l1 = 0.0, l2 = 0.0, l3 = 0.0;
#if defined(__SSE2__)
  __m128d s01 = _mm_setzero_pd(), s23 = _mm_setzero_pd();
  for (; j + 4 <= n; j += 4) {
    s01 = _mm_add_pd(s01, _mm_sqrt_pd(_mm_loadu_pd(a + j)));
    s23 = _mm_add_pd(s23, _mm_sqrt_pd(_mm_loadu_pd(a + j + 2)));
  }
  if (j + 2 <= n) {
    s01 = _mm_add_pd(s01, _mm_sqrt_pd(_mm_loadu_pd(a + j)));
    j += 2;
  }
  alignas(16) double t[4];
  _mm_store_pd(t, s01);
  _mm_store_pd(t + 2, s23);
  l0 = t[0];
  l1 = t[1];
  l2 = t[2];
  l3 = t[3];
#else
  for (; j + 4 <= n; j += 4) {
    l0 += std::sqrt(a[j]);
    l1 += std::sqrt(a[j + 1]);
    l2 += std::sqrt(a[j + 2]);
    l3 += std::sqrt(a[j + 3]);
  }
  if (j + 2 <= n) {
    l0 += std::sqrt(a[j]);
    l1 += std::sqrt(a[j + 1]);
    j += 2;
  }
#endif
  double s = (l0 + l1) + (l2 + l3);
  if (j < n) s += std::sqrt(a[j]);
  return s;
}

/// The n smallest of a[0, m) (0 < n <= m) moved to a[0, n); returns the n-th smallest.
double take_smallest(double* a, std::size_t m, std::size_t n) {
  if (m <= 16) {
    double t[16];
    sort_small(a, m, t);
    std::copy(t, t + n, a);
    return t[n - 1];
  }
  select_smallest(a, m, n - 1);
  return a[n - 1];
}

}  // namespace slampost::filters::detail
