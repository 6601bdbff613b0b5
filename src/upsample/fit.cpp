// Fitting the local MLS surface of every input point: the weighted moments (SSE2 where
// available), the plane from the covariance's smallest eigenvector, the height polynomial by an
// unrolled LDL^T solve.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <limits>
#include <vector>

#include "../search/lane_table.hpp"
#include "fit.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace slampost::upsample::detail {

namespace {

/// The first pass of accumulate_order2: each neighbour's offset from the mean projected on the
/// plane's axes u, v (U, V) and its normal n (F), and the exponent of its weight,
/// W = -|offset|^2 / sq_radius (exp is applied after, in a pass of its own).
inline void project_neighbours(const double* dx, const double* dy, const double* dz, std::size_t N,
                               const Eigen::Vector3d& mean_rel, const Eigen::Vector3d& n,
                               const Eigen::Vector3d& u, const Eigen::Vector3d& v, double sq_radius,
                               double* W, double* U, double* V, double* F) {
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
  project_neighbours(dx, dy, dz, N, mean_rel, n, u, v, sq_radius, W, U, V, F);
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
      const __m128d vu = _mm_set_pd(U[j], V[j]);  // (v, u)
      const __m128d p1 = _mm_mul_pd(ww, vu);      // (wv, wu)
      const __m128d p2 = _mm_mul_pd(p1, vv);      // (wv2, wuv)
      const __m128d p3 = _mm_mul_pd(p2, vv);      // (wv3, wuv2)
      const __m128d q1 = _mm_mul_pd(_mm_unpackhi_pd(p1, ww), _mm_set_pd(F[j], U[j]));  // (wu2, wf)
      const __m128d q2 =
          _mm_mul_pd(_mm_unpacklo_pd(q1, q1), _mm_set_pd(U[j], V[j]));  // (wu2v, wu3)
      const __m128d wf = _mm_unpackhi_pd(q1, q1);
      const __m128d t1 = _mm_mul_pd(wf, vu);  // (wf v, wf u)
      a_v1_u1 = _mm_add_pd(a_v1_u1, p1);
      a_v2_uv = _mm_add_pd(a_v2_uv, p2);
      a_v3_uv2 = _mm_add_pd(a_v3_uv2, p3);
      a_v4_uv3 = _mm_add_pd(a_v4_uv3, _mm_mul_pd(p3, vv));  // (wv3 v, wuv2 v)
      a_u2_b0 = _mm_add_pd(a_u2_b0, q1);
      a_u2v_u3 = _mm_add_pd(a_u2v_u3, q2);
      a_u2v2_u3v = _mm_add_pd(a_u2v2_u3v, _mm_mul_pd(q2, vv));                 // (wu2v v, wu3 v)
      a_u4_b5 = _mm_add_pd(a_u4_b5, _mm_mul_pd(_mm_unpackhi_pd(q2, t1), uu));  // (wu3 u, wf u u)
      a_b1_b3 = _mm_add_pd(a_b1_b3, t1);
      a_b2_b4 = _mm_add_pd(a_b2_b4, _mm_mul_pd(t1, vv));  // (wf v v, wf u v)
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
  const double packed[21] = {m00,                            // (0,0)
                             m01, m02,                       // (1,0) (1,1)
                             m02, m03, m04,                  // (2,*)
                             m10, m11, m12, m20,             // (3,*)
                             m11, m12, m13, m21, m22,        // (4,*)
                             m20, m21, m22, m30, m31, m40};  // (5,*)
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

/// Cells with more points than this are searched for identical positions.
constexpr std::size_t kDuplicateScanCell = 128;

/// For clouds with clusters of identical points (vSLAM maps have them): rep[s] is the first
/// sorted slot at slot s's exact position (bit pattern), or s itself. Identical positions lie in
/// one cell and see the same neighbours in the same order, so their fits are the same bits: one
/// is computed and copied, instead of each point of a cluster of m scanning all m. Only cells
/// of more than kDuplicateScanCell points are scanned. Empty when nothing is shared.
std::vector<std::uint32_t> identical_slots(const search::CellGrid& grid, std::size_t n) {
  std::vector<std::uint32_t> rep;
  std::vector<std::uint32_t> ids;
  auto bits = [&](std::uint32_t s) {
    return std::array<std::uint32_t, 3>{std::bit_cast<std::uint32_t>(grid.xs[s]),
                                        std::bit_cast<std::uint32_t>(grid.ys[s]),
                                        std::bit_cast<std::uint32_t>(grid.zs[s])};
  };
  for (std::size_t s = 0; s < n;) {
    const auto c = grid.cell_of({grid.xs[s], grid.ys[s], grid.zs[s]});
    const std::size_t e = grid.start(grid.key(c[0], c[1], c[2]) + 1);
    if (e - s > kDuplicateScanCell) {
      ids.resize(e - s);
      for (std::size_t j = s; j < e; ++j) ids[j - s] = static_cast<std::uint32_t>(j);
      std::sort(ids.begin(), ids.end(), [&](std::uint32_t a, std::uint32_t b) {
        const auto ba = bits(a), bb = bits(b);
        return ba != bb ? ba < bb : a < b;
      });
      std::size_t g = 0;  // where the current group of equal positions starts in ids
      for (std::size_t j = 1; j < ids.size(); ++j) {
        if (bits(ids[g]) != bits(ids[j])) {
          g = j;
          continue;
        }
        if (rep.empty()) {
          rep.resize(n);
          for (std::size_t t = 0; t < n; ++t) rep[t] = static_cast<std::uint32_t>(t);
        }
        rep[ids[j]] = ids[g];
      }
    }
    s = std::max(e, s + 1);
  }
  return rep;
}

/// Per-thread buffers of fit_one.
struct FitScratch {
  std::vector<double> dx = std::vector<double>(256), dy = std::vector<double>(256),
                      dz = std::vector<double>(256), scratch;
  std::vector<std::uint32_t> hit = std::vector<std::uint32_t>(256);
};

/// The fit of the neighbours of pf in `grid` (cells at least R wide) within R, by p's radius
/// rule, into f.
void fit_one(const search::CellGrid& grid, const Eigen::Vector3f& pf, const MlsParams& p, int order,
             FitScratch& b, Fit& f) {
  const double R = p.search_radius, R2 = R * R;
  const auto R2f = static_cast<float>(R * R);
  const bool pcl_rule = p.radius_rule == RadiusRule::PclFloat;
  const int nc = order > 1 ? coeff_count(order) : 1;
  const float px = pf.x(), py = pf.y(), pz = pf.z();
  const auto cell = grid.cell_of(pf);
  std::size_t cnt = 0;
  // Pass 1: the candidates' slots that pass the radius test (branch-free compaction, in
  // candidate order). Pass 2: their exact double offsets.
  grid.for_each_run(cell[0], cell[1], cell[2], 1, [&](std::uint32_t rb, std::uint32_t re) {
    if (cnt + (re - rb) + 4 > b.hit.size()) b.hit.resize(2 * (cnt + (re - rb)) + 4);  // SIMD
    std::uint32_t* H = b.hit.data();
    if (pcl_rule) {
      std::uint32_t j = rb;
#if defined(__SSE2__)
      // Four candidates at a time, the same float operations in the same order as the
      // scalar loop below (so the same bits), compacted with a mask lookup.
      const __m128 vx = _mm_set1_ps(px), vy = _mm_set1_ps(py), vz = _mm_set1_ps(pz);
      const __m128 vr = _mm_set1_ps(R2f);
      for (; j + 4 <= re; j += 4) {
        const __m128 fx = _mm_sub_ps(vx, _mm_loadu_ps(grid.xs.data() + j));
        const __m128 fy = _mm_sub_ps(vy, _mm_loadu_ps(grid.ys.data() + j));
        const __m128 fz = _mm_sub_ps(vz, _mm_loadu_ps(grid.zs.data() + j));
        __m128 d2 = _mm_mul_ps(fx, fx);
        d2 = _mm_add_ps(d2, _mm_mul_ps(fy, fy));
        d2 = _mm_add_ps(d2, _mm_mul_ps(fz, fz));
        cnt = search::detail::append_lanes(H, cnt, j, _mm_movemask_ps(_mm_cmplt_ps(d2, vr)));
      }
#endif
      for (; j < re; ++j) {  // FLANN's L2_Simple<float>, then dist < float(R^2)
        const float fx = px - grid.xs[j], fy = py - grid.ys[j], fz = pz - grid.zs[j];
        float d2 = fx * fx;
        d2 += fy * fy;
        d2 += fz * fz;
        H[cnt] = j;
        cnt += d2 < R2f ? 1 : 0;
      }
      return;
    }
    for (std::uint32_t j = rb; j < re; ++j) {
      const double ex = static_cast<double>(grid.xs[j]) - px,
                   ey = static_cast<double>(grid.ys[j]) - py,
                   ez = static_cast<double>(grid.zs[j]) - pz;
      H[cnt] = j;
      cnt += (ex * ex + ey * ey + ez * ez <= R2) ? 1 : 0;
    }
  });
  if (cnt > b.dx.size()) {
    b.dx.resize(b.hit.size());
    b.dy.resize(b.hit.size());
    b.dz.resize(b.hit.size());
  }
  for (std::size_t k = 0; k < cnt; ++k) {
    const std::uint32_t j = b.hit[k];
    b.dx[k] = static_cast<double>(grid.xs[j]) - px;
    b.dy[k] = static_cast<double>(grid.ys[j]) - py;
    b.dz[k] = static_cast<double>(grid.zs[j]) - pz;
  }
  if (cnt < p.min_neighbors) {
    f.neighbors = static_cast<std::uint32_t>(cnt);
    f.poly_failed = false;
    f.state = FitState::Unfitted;
    return;
  }
  const Eigen::Vector3d q = pf.cast<double>();
  if (b.scratch.size() < 4 * cnt) b.scratch.resize(4 * b.dx.size());
  switch (nc) {
    case 6:
      fit_neighbourhood<6>(b.dx.data(), b.dy.data(), b.dz.data(), cnt, q, order, R2,
                           b.scratch.data(), f);
      break;
    case 10:
      fit_neighbourhood<10>(b.dx.data(), b.dy.data(), b.dz.data(), cnt, q, order, R2,
                            b.scratch.data(), f);
      break;
    default:
      fit_neighbourhood<1>(b.dx.data(), b.dy.data(), b.dz.data(), cnt, q, order, R2,
                           b.scratch.data(), f);
      break;
  }
}

}  // namespace

huge_vector<Fit> fit_all(const search::CellGrid& grid, std::size_t n, const MlsParams& p, int order,
                         bool share_identical) {
  huge_vector<Fit> fits(n);  // whole huge pages, not zero-filled: every entry is written
  if (n == 0) return fits;
  const std::vector<std::uint32_t> rep =
      share_identical ? identical_slots(grid, n) : std::vector<std::uint32_t>{};
  p.parallel.for_range(n, 256, [&](std::size_t begin, std::size_t end) {
    FitScratch b;
    for (std::size_t s = begin; s < end; ++s) {
      if (!rep.empty() && rep[s] != s) continue;  // copied from its representative below
      fit_one(grid, Eigen::Vector3f(grid.xs[s], grid.ys[s], grid.zs[s]), p, order, b,
              fits[grid.order[s]]);
    }
  });
  if (!rep.empty())
    p.parallel.for_range(n, 4096, [&](std::size_t b, std::size_t e) {
      for (std::size_t s = b; s < e; ++s)
        if (rep[s] != s) fits[grid.order[s]] = fits[grid.order[rep[s]]];
    });
  return fits;
}

void fit_queries(const search::CellGrid& grid, std::span<const Eigen::Vector3f> queries,
                 const MlsParams& p, int order, std::span<Fit> fits) {
  p.parallel.for_range(queries.size(), 256, [&](std::size_t begin, std::size_t end) {
    FitScratch b;
    for (std::size_t i = begin; i < end; ++i) fit_one(grid, queries[i], p, order, b, fits[i]);
  });
}

}  // namespace slampost::upsample::detail
