#pragma once
// Internal to src/upsample: one point's local MLS surface (PCL's MLSResult), the projections
// onto it (PCL's projectPoint / projectQueryPoint and their variants) and the fitting of every
// input point (fit.cpp).
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>

#include "slampost/core/memory.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::upsample::detail {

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

inline int coeff_count(int order) {
  return (order + 1) * (order + 2) / 2;
}

struct Derivatives {
  double z = 0, zu = 0, zv = 0, zuu = 0, zvv = 0, zuv = 0;
};

inline Derivatives derivatives(const Fit& f, int order, double u, double v) {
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

inline Projected onto_plane(const Fit& f, double u, double v) {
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
inline Projected simple_poly(const Fit& f, int order, double u, double v, bool with_normal = true) {
  double z, zu, zv;
  height_gradient(f, order, u, v, z, zu, zv);
  Projected pr{f.mean + u * f.u + v * f.v + z * f.n, f.n, z};
  if (with_normal) pr.normal = (f.n - zu * f.u - zv * f.v).normalized();
  return pr;
}

/// PCL's Newton iteration to the closest point of the height surface (with an iteration cap and
/// a fall-back to the simple projection when it does not converge to a finite point).
inline Projected orthogonal_poly(const Fit& f, int order, double u, double v, double w) {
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

inline bool uses_poly(const Fit& f, Projection m, std::uint32_t required) {
  return f.state == FitState::Polynomial && f.neighbors >= required && m != Projection::None;
}

/// A projection whose polynomial height is above the limit falls back onto the plane.
inline Projected limit(const Fit& f, const Projected& pr, double u, double v, double max_height,
                       bool& limited) {
  if (std::abs(pr.height) <= max_height) return pr;
  limited = true;
  return onto_plane(f, u, v);
}

/// PCL's projectQueryPoint.
inline Projected project_query(const Fit& f, int order, Projection m, std::uint32_t required,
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
inline Projected project_point(const Fit& f, int order, Projection m, std::uint32_t required,
                               const Eigen::Vector3d& p, double max_height, bool& limited) {
  const Eigen::Vector3d dp = p - f.mean;
  const double u = dp.dot(f.u), v = dp.dot(f.v), w = dp.dot(f.n);
  if (!uses_poly(f, m, required)) return onto_plane(f, u, v);
  if (m == Projection::Orthogonal)
    return limit(f, orthogonal_poly(f, order, u, v, w), u, v, max_height, limited);
  return limit(f, simple_poly(f, order, u, v), u, v, max_height, limited);
}

/// Fits every input point; fits[i] belongs to input point i. Points are visited in the grid's
/// cell order (neighbouring queries share their candidates in cache). `grid` holds the input
/// points with cells wider than the search radius. With share_identical, points at one exact
/// position get one fit, copied (the same bits as fitting each: tested with false).
huge_vector<Fit> fit_all(const search::CellGrid& grid, std::size_t n, const MlsParams& p, int order,
                         bool share_identical = true);

/// The fit at each query point (which need not be in the grid): its neighbours in `grid`
/// (cells at least search_radius wide) within search_radius, by p's radius rule and
/// min_neighbors, as fit_all fits an input point. fits.size() == queries.size().
void fit_queries(const search::CellGrid& grid, std::span<const Eigen::Vector3f> queries,
                 const MlsParams& p, int order, std::span<Fit> fits);

}  // namespace slampost::upsample::detail
