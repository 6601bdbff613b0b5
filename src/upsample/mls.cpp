#include "slampost/upsample/mls.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/core/random.hpp"
#include "../search/lane_table.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace slampost::upsample {

std::string_view to_string(Projection p) {
  switch (p) {
    case Projection::None:
      return "none";
    case Projection::Simple:
      return "simple";
    case Projection::Orthogonal:
      return "orthogonal";
  }
  return "?";
}

std::string_view to_string(Method m) {
  switch (m) {
    case Method::None:
      return "none";
    case Method::SampleLocalPlane:
      return "sample-local-plane";
    case Method::RandomUniformDensity:
      return "random-uniform-density";
    case Method::VoxelGridDilation:
      return "voxel-grid-dilation";
  }
  return "?";
}

Projection projection_from_string(std::string_view s) {
  for (auto p : {Projection::None, Projection::Simple, Projection::Orthogonal})
    if (s == to_string(p)) return p;
  throw ParameterError("unknown projection '" + std::string(s) +
                       "' (allowed: none, simple, orthogonal)");
}

Method method_from_string(std::string_view s) {
  for (auto m : {Method::None, Method::SampleLocalPlane, Method::RandomUniformDensity,
                 Method::VoxelGridDilation})
    if (s == to_string(m)) return m;
  throw ParameterError(
      "unknown upsampling method '" + std::string(s) +
      "' (allowed: none, sample-local-plane, random-uniform-density, voxel-grid-dilation)");
}

MlsParams pcl_compatible(MlsParams p) {
  p.bounds_margin = std::numeric_limits<double>::infinity();
  p.max_height = std::numeric_limits<double>::infinity();
  p.unfitted = Unfitted::Drop;
  p.radius_rule = RadiusRule::PclFloat;
  return p;
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

enum class FitState : std::uint8_t { Unfitted, Degenerate, Plane, Polynomial };

/// One point's local surface, as PCL's MLSResult.
/// Trivially constructible (the fits array is not zero-filled): fit_neighbourhood sets state,
/// neighbors and poly_failed always, the geometry when the state is Plane or Polynomial, and c
/// when it is Polynomial.
struct Fit {
  Eigen::Vector3d mean;  ///< the query point projected onto the plane (absolute coordinates)
  Eigen::Vector3d n, u, v;
  std::array<double, 10> c;  ///< height polynomial, PCL's order: u^i v^j for i, then j
  double curvature;
  std::uint32_t neighbors;
  FitState state;
  bool poly_failed;  ///< the polynomial system was singular: the plane is used
  bool valid() const { return state == FitState::Plane || state == FitState::Polynomial; }
};

int coeff_count(int order) {
  return (order + 1) * (order + 2) / 2;
}

struct Derivatives {
  double z = 0, zu = 0, zv = 0, zuu = 0, zvv = 0, zuv = 0;
};

Derivatives derivatives(const Fit& f, int order, double u, double v) {
  std::array<double, 6> up{}, vp{};
  up[0] = vp[0] = 1.0;
  for (int k = 1; k <= order + 1; ++k) {
    up[static_cast<std::size_t>(k)] = up[static_cast<std::size_t>(k - 1)] * u;
    vp[static_cast<std::size_t>(k)] = vp[static_cast<std::size_t>(k - 1)] * v;
  }
  Derivatives d;
  std::size_t j = 0;
  for (int ui = 0; ui <= order; ++ui)
    for (int vi = 0; vi <= order - ui; ++vi) {
      const double c = f.c[j++];
      const auto a = static_cast<std::size_t>(ui), b = static_cast<std::size_t>(vi);
      d.z += up[a] * vp[b] * c;
      if (ui >= 1) d.zu += c * ui * up[a - 1] * vp[b];
      if (vi >= 1) d.zv += c * vi * up[a] * vp[b - 1];
      if (ui >= 1 && vi >= 1) d.zuv += c * ui * up[a - 1] * vi * vp[b - 1];
      if (ui >= 2) d.zuu += c * ui * (ui - 1) * up[a - 2] * vp[b];
      if (vi >= 2) d.zvv += c * vi * (vi - 1) * up[a] * vp[b - 2];
    }
  return d;
}

struct Projected {
  Eigen::Vector3d point, normal;
  double height = 0.0;  ///< offset along the plane normal from the plane point at (u, v)
};

Projected onto_plane(const Fit& f, double u, double v) {
  return {f.mean + u * f.u + v * f.v, f.n, 0.0};
}

/// Height and gradient of the polynomial at (u, v) (closed forms for orders 2 and 3).
inline void height_gradient(const Fit& f, int order, double u, double v, double& z, double& zu,
                            double& zv) {
  const auto& c = f.c;
  if (order == 2) {  // c: 1, v, v^2, u, uv, u^2
    z = c[0] + v * (c[1] + v * c[2]) + u * (c[3] + v * c[4] + u * c[5]);
    zu = c[3] + v * c[4] + 2.0 * u * c[5];
    zv = c[1] + 2.0 * v * c[2] + u * c[4];
    return;
  }
  if (order == 3) {  // c: 1, v, v^2, v^3, u, uv, uv^2, u^2, u^2v, u^3
    z = c[0] + v * (c[1] + v * (c[2] + v * c[3])) +
        u * (c[4] + v * (c[5] + v * c[6]) + u * (c[7] + v * c[8] + u * c[9]));
    zu = c[4] + v * (c[5] + v * c[6]) + u * (2.0 * (c[7] + v * c[8]) + 3.0 * u * c[9]);
    zv = c[1] + v * (2.0 * c[2] + 3.0 * v * c[3]) + u * (c[5] + 2.0 * v * c[6] + u * c[8]);
    return;
  }
  const Derivatives d = derivatives(f, order, u, v);
  z = d.z;
  zu = d.zu;
  zv = d.zv;
}

/// PCL's projectPointSimpleToPolynomialSurface (the normal only when asked).
Projected simple_poly(const Fit& f, int order, double u, double v, bool with_normal = true) {
  double z, zu, zv;
  height_gradient(f, order, u, v, z, zu, zv);
  Projected pr{f.mean + u * f.u + v * f.v + z * f.n, f.n, z};
  if (with_normal) pr.normal = (f.n - zu * f.u - zv * f.v).normalized();
  return pr;
}

/// PCL's Newton iteration to the closest point of the height surface (with an iteration cap and
/// a fall-back to the simple projection when it does not converge to a finite point).
Projected orthogonal_poly(const Fit& f, int order, double u, double v, double w) {
  double gu = u, gv = v;
  Derivatives d = derivatives(f, order, u, v);
  double gw = d.z;
  const double dist1 = std::abs(gw - w);
  double dist2 = 0.0, err_total = 0.0;
  int it = 0;
  do {
    const double e1 = (gu - u) + d.zu * gw - d.zu * w;
    const double e2 = (gv - v) + d.zv * gw - d.zv * w;
    const double f1u = 1 + d.zuu * gw + d.zu * d.zu - d.zuu * w;
    const double f1v = d.zuv * gw + d.zu * d.zv - d.zuv * w;
    const double f2u = d.zuv * gw + d.zv * d.zu - d.zuv * w;
    const double f2v = 1 + d.zvv * gw + d.zv * d.zv - d.zvv * w;
    const double det = f1u * f2v - f1v * f2u;
    gu -= (f2v * e1 - f1v * e2) / det;
    gv -= (-f2u * e1 + f1u * e2) / det;
    d = derivatives(f, order, gu, gv);
    gw = d.z;
    dist2 = std::sqrt((gu - u) * (gu - u) + (gv - v) * (gv - v) + (gw - w) * (gw - w));
    err_total = std::sqrt(e1 * e1 + e2 * e2);
  } while (err_total > 1e-8 && dist2 < dist1 && ++it < 100);
  if (!(dist2 <= dist1) || !std::isfinite(gu) || !std::isfinite(gv) || !std::isfinite(gw))
    return simple_poly(f, order, u, v);  // diverging: PCL resets to the simple projection
  const Eigen::Vector3d n = (f.n - d.zu * f.u - d.zv * f.v).normalized();
  return {f.mean + gu * f.u + gv * f.v + gw * f.n, n, gw};
}

bool uses_poly(const Fit& f, Projection m, std::uint32_t required) {
  return f.state == FitState::Polynomial && f.neighbors >= required && m != Projection::None;
}

/// A projection whose polynomial height is above the limit falls back onto the plane.
Projected limit(const Fit& f, const Projected& pr, double u, double v, double max_height,
                bool& limited) {
  if (std::abs(pr.height) <= max_height) return pr;
  limited = true;
  return onto_plane(f, u, v);
}

/// PCL's projectQueryPoint.
Projected project_query(const Fit& f, int order, Projection m, std::uint32_t required,
                        const Eigen::Vector3d& q, double max_height, bool& limited) {
  if (!uses_poly(f, m, required)) return {f.mean, f.n, 0.0};
  if (m == Projection::Orthogonal) {
    const Eigen::Vector3d dq = q - f.mean;
    const double u = dq.dot(f.u), v = dq.dot(f.v), w = dq.dot(f.n);
    return limit(f, orthogonal_poly(f, order, u, v, w), u, v, max_height, limited);
  }
  Projected pr{f.mean + f.c[0] * f.n,
               (f.n - f.c[static_cast<std::size_t>(order + 1)] * f.u - f.c[1] * f.v).normalized(),
               f.c[0]};
  return limit(f, pr, 0.0, 0.0, max_height, limited);
}

/// PCL's projectPoint.
Projected project_point(const Fit& f, int order, Projection m, std::uint32_t required,
                        const Eigen::Vector3d& p, double max_height, bool& limited) {
  const Eigen::Vector3d dp = p - f.mean;
  const double u = dp.dot(f.u), v = dp.dot(f.v), w = dp.dot(f.n);
  if (!uses_poly(f, m, required)) return onto_plane(f, u, v);
  if (m == Projection::Orthogonal)
    return limit(f, orthogonal_poly(f, order, u, v, w), u, v, max_height, limited);
  return limit(f, simple_poly(f, order, u, v), u, v, max_height, limited);
}

/// Fits the surface of one neighbourhood. d = neighbour - query (exact, double), N entries.
/// Order 2: the 6x6 normal equations from the 15 weighted moments M(i, j) = sum w u^i v^j
/// (i + j <= 4) and the 6 sums w f phi_a. The weights, exp's calls, come first in their own
/// pass, so the accumulation loop keeps its 21 sums in registers.
void accumulate_order2(const double* dx, const double* dy, const double* dz, std::size_t N,
                       const Eigen::Vector3d& mean_rel, const Eigen::Vector3d& n,
                       const Eigen::Vector3d& u, const Eigen::Vector3d& v, double sq_radius,
                       double* scratch, double (&A)[21], double (&b)[6]) {
  double* W = scratch;
  double* U = scratch + N;
  double* V = scratch + 2 * N;
  double* F = scratch + 3 * N;
  std::size_t j0 = 0;
#if defined(__SSE2__)
  // Two neighbours at a time: each lane does exactly the scalar loop's operations, in its
  // order (no FMA contraction in SSE2), so the values are the same bits.
  {
    const __m128d mx = _mm_set1_pd(mean_rel.x()), my = _mm_set1_pd(mean_rel.y()),
                  mz = _mm_set1_pd(mean_rel.z());
    const __m128d ux = _mm_set1_pd(u.x()), uy = _mm_set1_pd(u.y()), uz = _mm_set1_pd(u.z());
    const __m128d vx = _mm_set1_pd(v.x()), vy = _mm_set1_pd(v.y()), vz = _mm_set1_pd(v.z());
    const __m128d nx = _mm_set1_pd(n.x()), ny = _mm_set1_pd(n.y()), nz = _mm_set1_pd(n.z());
    const __m128d sr = _mm_set1_pd(sq_radius), sign = _mm_set1_pd(-0.0);
    for (; j0 + 2 <= N; j0 += 2) {
      const __m128d ex = _mm_sub_pd(_mm_loadu_pd(dx + j0), mx);
      const __m128d ey = _mm_sub_pd(_mm_loadu_pd(dy + j0), my);
      const __m128d ez = _mm_sub_pd(_mm_loadu_pd(dz + j0), mz);
      auto dot = [&](__m128d a, __m128d b, __m128d c) {
        return _mm_add_pd(_mm_add_pd(_mm_mul_pd(ex, a), _mm_mul_pd(ey, b)), _mm_mul_pd(ez, c));
      };
      _mm_storeu_pd(U + j0, dot(ux, uy, uz));
      _mm_storeu_pd(V + j0, dot(vx, vy, vz));
      _mm_storeu_pd(F + j0, dot(nx, ny, nz));
      _mm_storeu_pd(W + j0, _mm_div_pd(_mm_xor_pd(dot(ex, ey, ez), sign), sr));  // -(d2) / R2
    }
  }
#endif
  for (std::size_t j = j0; j < N; ++j) {
    const double ex = dx[j] - mean_rel.x(), ey = dy[j] - mean_rel.y(), ez = dz[j] - mean_rel.z();
    U[j] = ex * u.x() + ey * u.y() + ez * u.z();
    V[j] = ex * v.x() + ey * v.y() + ez * v.z();
    F[j] = ex * n.x() + ey * n.y() + ez * n.z();
    W[j] = -(ex * ex + ey * ey + ez * ez) / sq_radius;
  }
  for (std::size_t j = 0; j < N; ++j) W[j] = std::exp(W[j]);
  double m00 = 0, m01 = 0, m02 = 0, m03 = 0, m04 = 0, m10 = 0, m11 = 0, m12 = 0, m13 = 0;
  double m20 = 0, m21 = 0, m22 = 0, m30 = 0, m31 = 0, m40 = 0;
  double b0 = 0, b1 = 0, b2 = 0, b3 = 0, b4 = 0, b5 = 0;
#if defined(__SSE2__)
  {
    // The same products and sums as the scalar loop below, two sums per register: every lane
    // accumulates one sum over the neighbours in order, with the scalar loop's operations.
    __m128d a_v1_u1 = _mm_setzero_pd(), a_v2_uv = _mm_setzero_pd(), a_v3_uv2 = _mm_setzero_pd();
    __m128d a_v4_uv3 = _mm_setzero_pd(), a_u2_b0 = _mm_setzero_pd(), a_u2v_u3 = _mm_setzero_pd();
    __m128d a_u2v2_u3v = _mm_setzero_pd(), a_u4_b5 = _mm_setzero_pd(), a_b1_b3 = _mm_setzero_pd();
    __m128d a_b2_b4 = _mm_setzero_pd();
    for (std::size_t j = 0; j < N; ++j) {
      const double w = W[j];
      m00 += w;
      const __m128d ww = _mm_set1_pd(w), uu = _mm_set1_pd(U[j]), vv = _mm_set1_pd(V[j]);
      const __m128d vu = _mm_set_pd(U[j], V[j]);                   // (v, u)
      const __m128d p1 = _mm_mul_pd(ww, vu);                        // (wv, wu)
      const __m128d p2 = _mm_mul_pd(p1, vv);                        // (wv2, wuv)
      const __m128d p3 = _mm_mul_pd(p2, vv);                        // (wv3, wuv2)
      const __m128d q1 = _mm_mul_pd(_mm_unpackhi_pd(p1, ww), _mm_set_pd(F[j], U[j]));  // (wu2, wf)
      const __m128d q2 = _mm_mul_pd(_mm_unpacklo_pd(q1, q1), _mm_set_pd(U[j], V[j]));  // (wu2v, wu3)
      const __m128d wf = _mm_unpackhi_pd(q1, q1);
      const __m128d t1 = _mm_mul_pd(wf, vu);                        // (wf v, wf u)
      a_v1_u1 = _mm_add_pd(a_v1_u1, p1);
      a_v2_uv = _mm_add_pd(a_v2_uv, p2);
      a_v3_uv2 = _mm_add_pd(a_v3_uv2, p3);
      a_v4_uv3 = _mm_add_pd(a_v4_uv3, _mm_mul_pd(p3, vv));          // (wv3 v, wuv2 v)
      a_u2_b0 = _mm_add_pd(a_u2_b0, q1);
      a_u2v_u3 = _mm_add_pd(a_u2v_u3, q2);
      a_u2v2_u3v = _mm_add_pd(a_u2v2_u3v, _mm_mul_pd(q2, vv));      // (wu2v v, wu3 v)
      a_u4_b5 = _mm_add_pd(a_u4_b5, _mm_mul_pd(_mm_unpackhi_pd(q2, t1), uu));  // (wu3 u, wf u u)
      a_b1_b3 = _mm_add_pd(a_b1_b3, t1);
      a_b2_b4 = _mm_add_pd(a_b2_b4, _mm_mul_pd(t1, vv));            // (wf v v, wf u v)
    }
    auto lo = [](__m128d x) { return _mm_cvtsd_f64(x); };
    auto hi = [](__m128d x) { return _mm_cvtsd_f64(_mm_unpackhi_pd(x, x)); };
    m01 = lo(a_v1_u1), m10 = hi(a_v1_u1);
    m02 = lo(a_v2_uv), m11 = hi(a_v2_uv);
    m03 = lo(a_v3_uv2), m12 = hi(a_v3_uv2);
    m04 = lo(a_v4_uv3), m13 = hi(a_v4_uv3);
    m20 = lo(a_u2_b0), b0 = hi(a_u2_b0);
    m21 = lo(a_u2v_u3), m30 = hi(a_u2v_u3);
    m22 = lo(a_u2v2_u3v), m31 = hi(a_u2v2_u3v);
    m40 = lo(a_u4_b5), b5 = hi(a_u4_b5);
    b1 = lo(a_b1_b3), b3 = hi(a_b1_b3);
    b2 = lo(a_b2_b4), b4 = hi(a_b2_b4);
  }
#else
  for (std::size_t j = 0; j < N; ++j) {
    const double w = W[j], uu = U[j], vv = V[j], wf = w * F[j];
    const double wv = w * vv, wv2 = wv * vv, wv3 = wv2 * vv;
    const double wu = w * uu, wuv = wu * vv, wuv2 = wuv * vv;
    const double wu2 = wu * uu, wu2v = wu2 * vv, wu3 = wu2 * uu;
    m00 += w;
    m01 += wv;
    m02 += wv2;
    m03 += wv3;
    m04 += wv3 * vv;
    m10 += wu;
    m11 += wuv;
    m12 += wuv2;
    m13 += wuv2 * vv;
    m20 += wu2;
    m21 += wu2v;
    m22 += wu2v * vv;
    m30 += wu3;
    m31 += wu3 * vv;
    m40 += wu3 * uu;
    b0 += wf;
    b1 += wf * vv;
    b2 += wf * vv * vv;
    b3 += wf * uu;
    b4 += wf * uu * vv;
    b5 += wf * uu * uu;
  }
#endif
  // phi = [1, v, v^2, u, uv, u^2] (PCL's order); A(a, c) = M(ia + ic, ja + jc), lower triangle
  // packed row by row.
  const double packed[21] = {m00,                                    // (0,0)
                             m01, m02,                               // (1,0) (1,1)
                             m02, m03, m04,                          // (2,*)
                             m10, m11, m12, m20,                     // (3,*)
                             m11, m12, m13, m21, m22,                // (4,*)
                             m20, m21, m22, m30, m31, m40};          // (5,*)
  for (int t = 0; t < 21; ++t) A[t] = packed[t];
  b[0] = b0;
  b[1] = b1;
  b[2] = b2;
  b[3] = b3;
  b[4] = b4;
  b[5] = b5;
}

/// Solves A x = b for the symmetric positive definite NC x NC matrix A (lower triangle packed
/// row by row) by an L D L^T factorisation (unit lower L, diagonal D), fully unrolled for the
/// fixed size. One division per pivot and no square root: the Cholesky form this replaced had
/// 6 square roots and 27 divisions on the fit's dependency chain (office1 fit 5 % faster).
/// False when A is not positive definite (a pivot <= 0 or NaN) or the solution is not finite.
template <int NC>
bool ldlt_solve(const double* A, const double* b, double* x) {
  double L[NC][NC];  // below the diagonal: L; W[i][j] = L[i][j] * D[j] is kept in the upper part
  double inv[NC];    // 1 / D
  for (int i = 0, t = 0; i < NC; ++i) {
    for (int j = 0; j < i; ++j, ++t) {
      double w = A[t];
      for (int p = 0; p < j; ++p) w -= L[p][i] * L[j][p];
      L[j][i] = w;
      L[i][j] = w * inv[j];
    }
    double d = A[t++];
    for (int p = 0; p < i; ++p) d -= L[p][i] * L[i][p];
    if (!(d > 0)) return false;
    inv[i] = 1.0 / d;
  }
  double y[NC];
  for (int i = 0; i < NC; ++i) {
    double t = b[i];
    for (int p = 0; p < i; ++p) t -= L[i][p] * y[p];
    y[i] = t;
  }
  bool finite = true;
  for (int i = NC - 1; i >= 0; --i) {
    double t = y[i] * inv[i];
    for (int p = i + 1; p < NC; ++p) t -= L[p][i] * x[p];
    x[i] = t;
    finite &= std::isfinite(x[i]);
  }
  return finite;
}

/// The eigenvalues (ascending) of the symmetric 3x3 `cov` and the eigenvector of the smallest:
/// bit for bit what Eigen's SelfAdjointEigenSolver::computeDirect gives (its own root and
/// kernel steps are called), without the two other eigenvectors in the usual case. Where
/// computeDirect takes one of its special branches (equal eigenvalues), it is called.
/// Why Eigen's internal steps rather than a copy of the method: which near-collinear
/// neighbourhoods count as degenerate depends on the last bits of this solve, and PCL parity
/// on the real scans depends on that (a re-implementation with reciprocal multiplications
/// fitted 187 more office1 points than PCL and failed PclParityMls.RealScans). Skipping the
/// two other eigenvectors (their square roots and divisions) made the office1 fit about 5 %
/// faster (1 thread, best of 12, four alternations).
void smallest_eigenpair(const Eigen::Matrix3d& cov, Eigen::Vector3d& evals, Eigen::Vector3d& n) {
  using Solver = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>;
  using Direct = Eigen::internal::direct_selfadjoint_eigenvalues<Solver, 3, false>;
  static_assert(EIGEN_VERSION_AT_LEAST(3, 3, 0), "the direct 3x3 solver's steps are Eigen 3.3+");
  // The steps of Direct::run, in its order.
  const double shift = cov.trace() / 3.0;
  Eigen::Matrix3d scaled = cov.selfadjointView<Eigen::Lower>();
  scaled.diagonal().array() -= shift;
  const double scale = scaled.cwiseAbs().maxCoeff();
  if (scale > 0) scaled /= scale;
  Eigen::Vector3d ev;
  Direct::computeRoots(scaled, ev);
  const double d0 = ev(2) - ev(1), d1 = ev(1) - ev(0);
  if (!((ev(2) - ev(0)) > Eigen::NumTraits<double>::epsilon()) || (d0 > d1 && !(d1 > 0))) {
    Solver es;
    es.computeDirect(cov);
    evals = es.eigenvalues();
    n = es.eigenvectors().col(0);
    return;
  }
  // Column 0 is the kernel of (scaled - ev(0) I) whichever eigenvector run() computes first.
  Eigen::Matrix3d tmp = scaled;
  tmp.diagonal().array() -= ev(0);
  Eigen::Vector3d representative;
  Direct::extract_kernel(tmp, n, representative);
  ev *= scale;
  ev.array() += shift;
  evals = ev;
}

template <int NC>
void fit_neighbourhood(const double* dx, const double* dy, const double* dz, std::size_t N,
                       const Eigen::Vector3d& q, int order, double sq_radius, double* scratch,
                       Fit& f) {
  f.neighbors = static_cast<std::uint32_t>(N);
  f.poly_failed = false;
  if (N < 3) {
    f.state = FitState::Unfitted;
    return;
  }
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < N; ++j) c += Eigen::Vector3d(dx[j], dy[j], dz[j]);
  c /= static_cast<double>(N);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t j = 0; j < N; ++j) {
    const Eigen::Vector3d e(dx[j] - c.x(), dy[j] - c.y(), dz[j] - c.z());
    cov.noalias() += e * e.transpose();
  }
  const double trace = cov.trace();
  if (!(trace > 0.0)) {
    f.state = FitState::Degenerate;
    return;
  }
  Eigen::Vector3d evals, n;
  smallest_eigenpair(cov, evals, n);
  // Collinear (or coincident) neighbours span no plane: PCL's eigen solver returns NaN there.
  if (!n.allFinite() || std::abs(n.squaredNorm() - 1.0) > 1e-6 || !(evals(1) > 1e-12 * trace)) {
    f.state = FitState::Degenerate;
    return;
  }
  f.curvature = std::abs(evals(0) / trace);
  const Eigen::Vector3d mean_rel = c.dot(n) * n;  // the query (origin) projected onto the plane
  f.mean = q + mean_rel;
  f.n = n;
  f.v = n.unitOrthogonal();
  f.u = n.cross(f.v);
  f.state = FitState::Plane;
  if constexpr (NC > 1) {
    if (N < static_cast<std::size_t>(NC)) return;
    // Weighted normal equations, lower triangle packed row by row.
    double A[NC * (NC + 1) / 2] = {};
    double b[NC] = {};
    double phi[NC];
    if constexpr (NC == 6)
      accumulate_order2(dx, dy, dz, N, mean_rel, n, f.u, f.v, sq_radius, scratch, A, b);
    for (std::size_t j = 0; NC != 6 && j < N; ++j) {
      const double ex = dx[j] - mean_rel.x(), ey = dy[j] - mean_rel.y(), ez = dz[j] - mean_rel.z();
      const double w = std::exp(-(ex * ex + ey * ey + ez * ez) / sq_radius);
      const double uc = ex * f.u.x() + ey * f.u.y() + ez * f.u.z();
      const double vc = ex * f.v.x() + ey * f.v.y() + ez * f.v.z();
      const double fc = ex * n.x() + ey * n.y() + ez * n.z();
      int k = 0;
      double up = 1.0;
      for (int ui = 0; ui <= order; ++ui) {
        double vp = 1.0;
        for (int vi = 0; vi <= order - ui; ++vi) {
          phi[k++] = up * vp;
          vp *= vc;
        }
        up *= uc;
      }
      int t = 0;
      for (int a = 0; a < NC; ++a) {
        const double wa = w * phi[a];
        b[a] += wa * fc;
        for (int c2 = 0; c2 <= a; ++c2) A[t++] += wa * phi[c2];
      }
    }
    double sol[NC];
    if (!ldlt_solve<NC>(A, b, sol)) {
      f.poly_failed = true;
      return;
    }
    for (int k = 0; k < NC; ++k) f.c[static_cast<std::size_t>(k)] = sol[k];
    f.state = FitState::Polynomial;
  }
}

/// Fits every input point; fits[i] belongs to input point i. Points are visited in the grid's
/// cell order (neighbouring queries share their candidates in cache).
huge_vector<Fit> fit_all(const search::CellGrid& grid, std::size_t n, const MlsParams& p,
                         int order) {
  huge_vector<Fit> fits(n);  // whole huge pages, not zero-filled: every entry is written
  if (n == 0) return fits;
  const double R = p.search_radius, R2 = R * R;
  const auto R2f = static_cast<float>(R * R);
  const bool pcl_rule = p.radius_rule == RadiusRule::PclFloat;
  const int nc = order > 1 ? coeff_count(order) : 1;
  p.parallel.for_range(n, 256, [&](std::size_t begin, std::size_t end) {
    std::vector<double> dx(256), dy(256), dz(256), scratch;
    std::vector<std::uint32_t> hit(256);
    for (std::size_t s = begin; s < end; ++s) {
      const float px = grid.xs[s], py = grid.ys[s], pz = grid.zs[s];
      const Eigen::Vector3f pf(px, py, pz);
      const auto cell = grid.cell_of(pf);
      std::size_t cnt = 0;
      // Pass 1: the candidates' slots that pass the radius test (branch-free compaction, in
      // candidate order). Pass 2: their exact double offsets.
      grid.for_each_run(cell[0], cell[1], cell[2], 1, [&](std::uint32_t b, std::uint32_t e) {
        if (cnt + (e - b) + 4 > hit.size()) hit.resize(2 * (cnt + (e - b)) + 4);  // SIMD: 3 spare
        std::uint32_t* H = hit.data();
        if (pcl_rule) {
          std::uint32_t j = b;
#if defined(__SSE2__)
          // Four candidates at a time, the same float operations in the same order as the
          // scalar loop below (so the same bits), compacted with a mask lookup.
          const __m128 vx = _mm_set1_ps(px), vy = _mm_set1_ps(py), vz = _mm_set1_ps(pz);
          const __m128 vr = _mm_set1_ps(R2f);
          for (; j + 4 <= e; j += 4) {
            const __m128 fx = _mm_sub_ps(vx, _mm_loadu_ps(grid.xs.data() + j));
            const __m128 fy = _mm_sub_ps(vy, _mm_loadu_ps(grid.ys.data() + j));
            const __m128 fz = _mm_sub_ps(vz, _mm_loadu_ps(grid.zs.data() + j));
            __m128 d2 = _mm_mul_ps(fx, fx);
            d2 = _mm_add_ps(d2, _mm_mul_ps(fy, fy));
            d2 = _mm_add_ps(d2, _mm_mul_ps(fz, fz));
            cnt = search::detail::append_lanes(H, cnt, j, _mm_movemask_ps(_mm_cmplt_ps(d2, vr)));
          }
#endif
          for (; j < e; ++j) {  // FLANN's L2_Simple<float>, then dist < float(R^2)
            const float fx = px - grid.xs[j], fy = py - grid.ys[j], fz = pz - grid.zs[j];
            float d2 = fx * fx;
            d2 += fy * fy;
            d2 += fz * fz;
            H[cnt] = j;
            cnt += d2 < R2f ? 1 : 0;
          }
          return;
        }
        for (std::uint32_t j = b; j < e; ++j) {
          const double ex = static_cast<double>(grid.xs[j]) - px,
                       ey = static_cast<double>(grid.ys[j]) - py,
                       ez = static_cast<double>(grid.zs[j]) - pz;
          H[cnt] = j;
          cnt += (ex * ex + ey * ey + ez * ez <= R2) ? 1 : 0;
        }
      });
      if (cnt > dx.size()) {
        dx.resize(hit.size());
        dy.resize(hit.size());
        dz.resize(hit.size());
      }
      for (std::size_t k = 0; k < cnt; ++k) {
        const std::uint32_t j = hit[k];
        dx[k] = static_cast<double>(grid.xs[j]) - px;
        dy[k] = static_cast<double>(grid.ys[j]) - py;
        dz[k] = static_cast<double>(grid.zs[j]) - pz;
      }
      Fit& f = fits[grid.order[s]];
      const Eigen::Vector3d q = pf.cast<double>();
      if (scratch.size() < 4 * cnt) scratch.resize(4 * dx.size());
      switch (nc) {
        case 6:
          fit_neighbourhood<6>(dx.data(), dy.data(), dz.data(), cnt, q, order, R2,
                                 scratch.data(), f);
          break;
        case 10:
          fit_neighbourhood<10>(dx.data(), dy.data(), dz.data(), cnt, q, order, R2,
                                 scratch.data(), f);
          break;
        default:
          fit_neighbourhood<1>(dx.data(), dy.data(), dz.data(), cnt, q, order, R2,
                                 scratch.data(), f);
          break;
      }
    }
  });
  return fits;
}

/// Nearest input point to q from the grid's 27-cell block (ties: smaller index); false when the
/// block cannot prove it (the caller then asks the kd-tree).
bool grid_nearest(const search::CellGrid& grid, const Eigen::Vector3f& q, std::uint32_t& best) {
  const auto cell = grid.cell_of(q);
  double bd = std::numeric_limits<double>::infinity();
  std::uint32_t bi = UINT32_MAX;
  grid.for_each_run(cell[0], cell[1], cell[2], 1, [&](std::uint32_t b, std::uint32_t e) {
    for (std::uint32_t j = b; j < e; ++j) {
      const double ex = static_cast<double>(grid.xs[j]) - q.x(),
                   ey = static_cast<double>(grid.ys[j]) - q.y(),
                   ez = static_cast<double>(grid.zs[j]) - q.z();
      const double d = ex * ex + ey * ey + ez * ez;
      if (d < bd || (d == bd && grid.order[j] < bi)) {
        bd = d;
        bi = grid.order[j];
      }
    }
  });
  if (bi == UINT32_MAX) return false;
  const double clear = grid.block_clearance(q, cell[0], cell[1], cell[2], 1);
  if (!(std::sqrt(bd) < clear)) return false;
  best = bi;
  return true;
}

/// PCL's SampleLocalPlane grid: float accumulation, u^2 + v^2 < a^2 in float vs double.
std::vector<std::pair<float, float>> local_plane_grid(double a, double s) {
  std::vector<std::pair<float, float>> g;
  const auto af = static_cast<float>(a), sf = static_cast<float>(s);
  for (float u = -af; u <= a; u += sf)
    for (float v = -af; v <= a; v += sf)
      if (u * u + v * v < a * a) g.emplace_back(u, v);
  return g;
}

void validate(const MlsParams& p) {
  auto positive = [](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v))
      throw ParameterError(std::string(name) + " must be a finite length > 0 (got " +
                           std::to_string(v) + ")");
  };
  positive(p.search_radius, "search radius");
  if (p.order < 0 || p.order > 3)
    throw ParameterError("polynomial order must be 0, 1, 2 or 3 (got " + std::to_string(p.order) +
                         ")");
  switch (p.method) {
    case Method::None:
      break;
    case Method::SampleLocalPlane:
      positive(p.upsampling_radius, "upsampling radius");
      positive(p.upsampling_step, "upsampling step");
      if (2.0 * p.upsampling_radius / p.upsampling_step > 1e4)
        throw ParameterError("upsampling step " + std::to_string(p.upsampling_step) +
                             " is too small for radius " + std::to_string(p.upsampling_radius) +
                             " (more than 10^8 samples per point)");
      break;
    case Method::RandomUniformDensity:
      if (p.point_density <= 0)
        throw ParameterError("point density must be > 0 (got " + std::to_string(p.point_density) +
                             ")");
      break;
    case Method::VoxelGridDilation:
      positive(p.voxel_size, "voxel size");
      if (p.dilation_iterations < 0 || p.dilation_iterations > 1000)
        throw ParameterError("dilation iterations must be in 0..1000 (got " +
                             std::to_string(p.dilation_iterations) + ")");
      break;
  }
  if (p.max_output_points == 0) throw ParameterError("max output points must be > 0");
  for (double g : {p.bounds_margin, p.max_height})
    if (std::isnan(g) || (g < 0.0 && g != kAuto))
      throw ParameterError("guard-rail lengths must be >= 0, +infinity, or automatic");
}

__extension__ using U128 = unsigned __int128;

/// Even thinning from T to M outputs: output j survives iff floor((j+1)M/T) > floor(jM/T),
/// and goes to slot floor((j+1)M/T) - 1.
struct Thinning {
  std::size_t total, keep;
  bool active() const { return keep < total; }
  bool dest(std::size_t j, std::size_t& slot) const {
    if (!active()) {
      slot = j;
      return true;
    }
    const auto a = static_cast<U128>(j) * keep / total;
    const auto b = static_cast<U128>(j + 1) * keep / total;
    if (b == a) return false;
    slot = static_cast<std::size_t>(b) - 1;
    return true;
  }
};

std::size_t checked_limit(std::size_t total, const MlsParams& p, const char* what) {
  if (total <= p.max_output_points) return total;
  if (p.output_limit == OutputLimit::Fail)
    throw ParameterError(std::string(what) + " would produce " + std::to_string(total) +
                         " points, more than the limit of " + std::to_string(p.max_output_points) +
                         " (raise --max-points, or --cap to thin the output to it)");
  return p.max_output_points;
}

/// The voxel set of PCL's MLSVoxelGrid, as sorted keys x*D*D + y*D + z.
struct VoxelGrid {
  Eigen::Vector3f min;
  float size;
  std::uint64_t D;
  std::vector<std::uint64_t> keys;

  Eigen::Vector3f corner(std::uint64_t key) const {
    const auto x = static_cast<int>(key / (D * D)), y = static_cast<int>((key % (D * D)) / D),
               z = static_cast<int>(key % D);
    return {static_cast<float>(x) * size + min.x(), static_cast<float>(y) * size + min.y(),
            static_cast<float>(z) * size + min.z()};
  }
};

/// Union of keys shifted by -step, 0, +step (sorted, unique). Returns false, leaving `out`
/// partial, as soon as the union exceeds `limit`.
bool dilate_axis(const std::vector<std::uint64_t>& in, std::uint64_t step, std::size_t limit,
                 std::vector<std::uint64_t>& out) {
  out.clear();
  const std::size_t want = std::min(3 * in.size(), limit + 1);
  if (out.capacity() < want) {
    out = {};
    resize_huge(out, want);
    out.clear();
  }
  const std::size_t n = in.size();
  std::size_t a = 0, b = 0, c = 0;  // cursors of in - step, in, in + step
  std::uint64_t last = UINT64_MAX;
  while (a < n || b < n || c < n) {
    std::uint64_t m = UINT64_MAX;
    if (a < n) m = std::min(m, in[a] - step);
    if (b < n) m = std::min(m, in[b]);
    if (c < n) m = std::min(m, in[c] + step);
    if (a < n && in[a] - step == m) ++a;
    if (b < n && in[b] == m) ++b;
    if (c < n && in[c] + step == m) ++c;
    if (m != last) {
      if (out.size() >= limit) return false;
      out.push_back(m);
      last = m;
    }
  }
  return true;
}

}  // namespace

std::size_t sample_local_plane_count(double upsampling_radius, double step) {
  return local_plane_grid(upsampling_radius, step).size();
}

MlsResult mls(const PointCloud& cloud, const MlsParams& params) {
  const auto t0 = Clock::now();
  validate(params);
  cloud.validate();  // every attribute as long as the positions (InputError otherwise)
  const MlsParams& p = params;
  const double R = p.search_radius;
  MlsResult r;
  const std::size_t n = cloud.size();
  r.input_points = n;
  r.bounds_margin = p.bounds_margin == kAuto ? R : p.bounds_margin;
  r.max_height = p.max_height == kAuto ? R : p.max_height;
  const int order = p.order;
  const auto nc = static_cast<std::uint32_t>(coeff_count(order));
  if (n > UINT32_MAX - 1) throw ParameterError("mls: more than 2^32 - 2 input points");

  const auto pts = std::span<const Eigen::Vector3f>(cloud.positions);
  const auto [glo, ghi] = search::robust_bounds(pts, 0.001, p.parallel);
  // Cells a little wider than R: every candidate within R (under either radius rule) lies in
  // the 27-cell block around the query's cell.
  const search::CellGrid grid(pts, R * (1 + 1e-5),
                              std::max<std::size_t>(8 * n, std::size_t{1} << 22), glo, ghi,
                              p.parallel);
  const huge_vector<Fit> fits = fit_all(grid, n, p, order);
  {
    // Counts (integer sums: the same for any thread count and chunking).
    std::atomic<std::size_t> fitted{0}, poly{0}, unfitted{0}, degenerate{0}, failed{0};
    p.parallel.for_range(n, 8192, [&](std::size_t b, std::size_t e) {
      std::size_t c[5] = {};
      for (std::size_t i = b; i < e; ++i) {
        const Fit& f = fits[i];
        c[0] += f.valid();
        c[1] += f.state == FitState::Polynomial;
        c[2] += f.state == FitState::Unfitted;
        c[3] += f.state == FitState::Degenerate;
        c[4] += f.poly_failed;
      }
      fitted += c[0];
      poly += c[1];
      unfitted += c[2];
      degenerate += c[3];
      failed += c[4];
    });
    r.fitted += fitted;
    r.polynomial_fits += poly;
    r.unfitted += unfitted;
    r.degenerate += degenerate;
    r.failed_polynomials += failed;
  }
  r.seconds.fit = since(t0);
  const auto t1 = Clock::now();
  const bool keep_unfitted = p.unfitted == Unfitted::Keep;

  // Output counts: per input point (offsets), or per voxel.
  std::vector<std::uint64_t> offsets;
  std::vector<std::pair<float, float>> plane_grid;
  if (p.method == Method::SampleLocalPlane)
    plane_grid = local_plane_grid(p.upsampling_radius, p.upsampling_step);
  auto rud_count = [&](const Fit& f) {
    return static_cast<long long>(
        std::floor(p.point_density / 2.0 / static_cast<double>(f.neighbors)));
  };
  VoxelGrid vg;
  std::size_t total = 0;
  if (p.method != Method::VoxelGridDilation) {
    offsets.assign(n + 1, 0);
    p.parallel.for_range(n, 8192, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        const Fit& f = fits[i];
        std::uint64_t c = 0;
        if (!f.valid())
          c = keep_unfitted ? 1 : 0;
        else if (p.method == Method::None)
          c = 1;
        else if (p.method == Method::SampleLocalPlane)
          c = plane_grid.size();
        else
          c = static_cast<std::uint64_t>(std::max(1LL, rud_count(f)));
        offsets[i + 1] = c;
      }
    });
    for (std::size_t i = 0; i < n; ++i) offsets[i + 1] += offsets[i];
    total = offsets[n];
  } else if (n > 0) {
    // PCL's MLSVoxelGrid, in float as PCL computes it.
    Eigen::Vector3f bmin = cloud.positions[0], bmax = cloud.positions[0];
    for (const auto& q : cloud.positions) {
      bmin = bmin.cwiseMin(q);
      bmax = bmax.cwiseMax(q);
    }
    vg.size = static_cast<float>(p.voxel_size);
    const float pad = vg.size * static_cast<float>(p.dilation_iterations + 1);
    bmin -= Eigen::Vector3f::Constant(pad);
    bmax += Eigen::Vector3f::Constant(pad);
    const Eigen::Vector3f ext = bmax - bmin;
    const double max_size = std::max({ext.x(), ext.y(), ext.z()});
    const double dd = std::ceil(max_size / static_cast<double>(vg.size));
    if (!(dd <= 2097152.0))
      throw ParameterError("voxel size " + std::to_string(p.voxel_size) +
                           " is too small for the cloud's extent " + std::to_string(max_size) +
                           " (more than 2^21 voxels along an axis)");
    vg.D = std::max<std::uint64_t>(static_cast<std::uint64_t>(dd), 1);
    vg.min = bmin;
    const std::uint64_t D = vg.D;
    std::vector<std::uint64_t> keys;
    resize_huge(keys, n);
    for (std::size_t i = 0; i < n; ++i) {
      std::array<std::uint64_t, 3> c{};
      for (int a = 0; a < 3; ++a) {
        const float t = (cloud.positions[i][a] - bmin[a]) / vg.size;
        c[static_cast<std::size_t>(a)] =
            std::min<std::uint64_t>(static_cast<std::uint64_t>(std::max(t, 0.0f)), D - 1);
      }
      keys[i] = c[0] * D * D + c[1] * D + c[2];
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    if (keys.size() > p.max_output_points) checked_limit(keys.size(), p, "voxel-grid dilation");
    std::vector<std::uint64_t> a, b;
    const std::size_t hard = p.max_output_points;
    for (int it = 0; it < p.dilation_iterations; ++it) {
      const bool ok = dilate_axis(keys, 1, hard, a) && dilate_axis(a, D, hard, b) &&
                      dilate_axis(b, D * D, hard, a);
      if (!ok) {
        if (p.output_limit == OutputLimit::Fail)
          throw ParameterError("voxel-grid dilation: iteration " + std::to_string(it + 1) +
                               " would exceed the limit of " + std::to_string(p.max_output_points) +
                               " points (raise --max-points, or --cap)");
        break;
      }
      keys.swap(a);
      r.dilation_iterations_done = it + 1;
    }
    vg.keys = std::move(keys);
    r.voxels = vg.keys.size();
    total = vg.keys.size();
    if (keep_unfitted)
      for (std::size_t i = 0; i < n; ++i) total += !fits[i].valid();
  }

  const std::size_t kept_total = checked_limit(total, p, std::string(to_string(p.method)).c_str());
  const Thinning thin{total, kept_total};
  r.capped = total - kept_total;

  // Output slots: every slot in [0, kept_total) is written once, by the output it receives,
  // or marked dead (dropped by a guard rail / voxel without a fit) and compacted away after.
  constexpr std::uint32_t kDead = UINT32_MAX;
  const bool normals = p.compute_normals;
  std::vector<Eigen::Vector3f> pos, nrm;
  std::vector<std::uint32_t> src;
  std::vector<float> curv;
  resize_huge(pos, kept_total);
  resize_huge(src, kept_total);
  if (normals) {
    resize_huge(nrm, kept_total);
    resize_huge(curv, kept_total);
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (n > 0) {
    lo = hi = cloud.positions[0].cast<double>();
    for (const auto& q : cloud.positions) {
      lo = lo.cwiseMin(q.cast<double>());
      hi = hi.cwiseMax(q.cast<double>());
    }
    lo.array() -= r.bounds_margin;
    hi.array() += r.bounds_margin;
  }
  const Eigen::Vector3f lof = lo.cast<float>(), hif = hi.cast<float>();
  const bool check_bounds = std::isfinite(r.bounds_margin);

  struct Tally {
    std::size_t limited = 0, dropped = 0, dead = 0, kept_unfitted = 0;
  };
  auto put = [&](Tally& t, std::size_t j, const Projected& pr, std::uint32_t source,
                 double curvature) {
    std::size_t slot;
    if (!thin.dest(j, slot)) return;
    const Eigen::Vector3f q = pr.point.cast<float>();
    if (!q.allFinite() ||
        (check_bounds && ((q.array() < lof.array()).any() || (q.array() > hif.array()).any() ||
                          (q.cast<double>().array() < lo.array()).any() ||
                          (q.cast<double>().array() > hi.array()).any()))) {
      src[slot] = kDead;
      ++t.dropped;
      ++t.dead;
      return;
    }
    pos[slot] = q;
    src[slot] = source;
    if (normals) {
      nrm[slot] = pr.normal.cast<float>();
      curv[slot] = static_cast<float>(curvature);
    }
  };
  auto put_dead = [&](Tally& t, std::size_t j) {
    std::size_t slot;
    if (!thin.dest(j, slot)) return;
    src[slot] = kDead;
    ++t.dead;
  };
  auto put_unchanged = [&](Tally& t, std::size_t j, std::size_t i) {
    std::size_t slot;
    if (!thin.dest(j, slot)) return;
    pos[slot] = cloud.positions[i];
    src[slot] = static_cast<std::uint32_t>(i);
    if (normals) {
      nrm[slot] = Eigen::Vector3f::Zero();
      curv[slot] = 0.0f;
    }
    ++t.kept_unfitted;
  };

  constexpr std::size_t kBlock = 1024;
  const double mh = r.max_height;
  std::vector<Tally> tallies;
  if (p.method != Method::VoxelGridDilation) {
    const std::size_t blocks = (n + kBlock - 1) / kBlock;
    tallies.assign(blocks, Tally{});
    p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
      for (std::size_t blk = b0; blk < b1; ++blk) {
        Tally& t = tallies[blk];
        const std::size_t e = std::min(n, (blk + 1) * kBlock);
        for (std::size_t i = blk * kBlock; i < e; ++i) {
          const Fit& f = fits[i];
          std::size_t j = offsets[i];
          if (offsets[i + 1] == j) continue;
          if (!f.valid()) {
            put_unchanged(t, j, i);
            continue;
          }
          const auto source = static_cast<std::uint32_t>(i);
          bool lim = false;
          if (p.method == Method::None) {
            put(t, j,
                project_query(f, order, p.projection, nc, cloud.positions[i].cast<double>(), mh,
                              lim),
                source, f.curvature);
            t.limited += lim;
          } else if (p.method == Method::SampleLocalPlane) {
            const bool poly = f.state == FitState::Polynomial;
            for (const auto& [u, v] : plane_grid) {
              lim = false;
              const Projected pr =
                  poly ? limit(f, simple_poly(f, order, u, v, normals), u, v, mh, lim)
                       : onto_plane(f, u, v);
              t.limited += lim;
              put(t, j++, pr, source, f.curvature);
            }
          } else {
            const long long want = rud_count(f);
            if (want <= 0) {
              put(t, j,
                  project_query(f, order, p.projection, nc, cloud.positions[i].cast<double>(), mh,
                                lim),
                  source, f.curvature);
              t.limited += lim;
              continue;
            }
            Rng rng(Rng(p.seed ^ 0x5DEECE66Dull).next() + Rng::kGolden * (i + 1));
            const double half = R / 2.0, lim2 = R * R / 4.0;
            const bool poly = order > 1 && f.state == FitState::Polynomial && f.neighbors >= 5 * nc;
            for (long long added = 0; added < want;) {
              const double u = (2.0 * rng.uniform() - 1.0) * half,
                           v = (2.0 * rng.uniform() - 1.0) * half;
              if (u * u + v * v > lim2) continue;
              lim = false;
              const Projected pr =
                  poly ? limit(f, simple_poly(f, order, u, v, normals), u, v, mh, lim)
                       : onto_plane(f, u, v);
              t.limited += lim;
              put(t, j++, pr, source, f.curvature);
              ++added;
            }
          }
        }
      }
    });
  } else if (n > 0) {
    const std::size_t nv = vg.keys.size();
    const std::size_t blocks = (nv + kBlock - 1) / kBlock;
    tallies.assign(blocks, Tally{});
    // Nearest input point of every voxel corner: from the grid where it can prove it, else
    // from a kd-tree (built only when needed).
    std::vector<std::uint32_t> nearest;
    resize_huge(nearest, nv);
    std::vector<char> unresolved(blocks, 0);
    // Corners lie within about (iterations + 1) voxels of a point: cells of that size keep
    // the 27-cell candidate block small and prove most nearest points.
    const double h =
        std::max(p.voxel_size * (p.dilation_iterations + 1), 1e-9 * (ghi - glo).norm());
    const search::CellGrid near_grid(pts, h, std::max<std::size_t>(8 * n, std::size_t{1} << 22),
                                     glo, ghi, p.parallel);
    p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
      for (std::size_t blk = b0; blk < b1; ++blk)
        for (std::size_t k = blk * kBlock; k < std::min(nv, (blk + 1) * kBlock); ++k)
          if (!grid_nearest(near_grid, vg.corner(vg.keys[k]), nearest[k])) {
            nearest[k] = kDead;
            unresolved[blk] = 1;
          }
    });
    if (std::find(unresolved.begin(), unresolved.end(), 1) != unresolved.end()) {
      const search::KdTree tree(cloud);
      p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
        for (std::size_t blk = b0; blk < b1; ++blk) {
          if (!unresolved[blk]) continue;
          for (std::size_t k = blk * kBlock; k < std::min(nv, (blk + 1) * kBlock); ++k) {
            if (nearest[k] != kDead) continue;
            double d2 = 0;
            tree.knn(vg.corner(vg.keys[k]), 1, &nearest[k], &d2);
          }
        }
      });
    }
    p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
      for (std::size_t blk = b0; blk < b1; ++blk) {
        Tally& t = tallies[blk];
        for (std::size_t k = blk * kBlock; k < std::min(nv, (blk + 1) * kBlock); ++k) {
          const std::uint32_t nn = nearest[k];
          const Fit& f = fits[nn];
          if (!f.valid()) {
            put_dead(t, k);
            continue;
          }
          bool lim = false;
          put(t, k,
              project_point(f, order, p.projection, 5 * nc, vg.corner(vg.keys[k]).cast<double>(),
                            mh, lim),
              nn, f.curvature);
          t.limited += lim;
        }
      }
    });
    if (keep_unfitted) {
      tallies.emplace_back();
      std::size_t j = nv;
      for (std::size_t i = 0; i < n; ++i)
        if (!fits[i].valid()) put_unchanged(tallies.back(), j++, i);
    }
  }
  std::size_t dead = 0;
  for (const Tally& t : tallies) {
    r.height_limited += t.limited;
    r.dropped_outside_bounds += t.dropped;
    r.kept_unfitted += t.kept_unfitted;
    dead += t.dead;
  }
  std::size_t m = kept_total;
  if (dead > 0) {
    m = 0;
    for (std::size_t s = 0; s < kept_total; ++s) {
      if (src[s] == kDead) continue;
      pos[m] = pos[s];
      src[m] = src[s];
      if (normals) {
        nrm[m] = nrm[s];
        curv[m] = curv[s];
      }
      ++m;
    }
    pos.resize(m);
    src.resize(m);
    if (normals) {
      nrm.resize(m);
      curv.resize(m);
    }
  }

  // The output cloud: attributes of each source point, positions/normals from the fits.
  PointCloud& o = r.cloud;
  o.positions = std::move(pos);
  r.source = std::move(src);
  if (cloud.has_colors()) {
    resize_huge(o.colors, m);
    for (std::size_t s = 0; s < m; ++s) o.colors[s] = cloud.colors[r.source[s]];
  }
  for (const Attribute& a : cloud.attributes) {
    if (normals && a.name == "curvature") continue;
    Attribute b2{a.name, a.type, {}};
    resize_huge(b2.values, m);
    for (std::size_t s = 0; s < m; ++s) b2.values[s] = a.values[r.source[s]];
    o.attributes.push_back(std::move(b2));
  }
  if (normals) {
    o.normals = std::move(nrm);
    Attribute c{"curvature", ScalarType::Float32, {}};
    resize_huge(c.values, m);
    for (std::size_t s = 0; s < m; ++s) c.values[s] = curv[s];
    o.attributes.push_back(std::move(c));
  }
  r.seconds.upsample = since(t1);
  r.seconds.total = since(t0);
  return r;
}

}  // namespace slampost::upsample
