// The simulator's reference: dense samples of the scene's surface (area-uniform on a mesh, over
// the cells of a sparse scan, a dense scan itself) and those a keyframe sees (surface.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"
#include "surface.hpp"

namespace slampost::sim::detail {

void reference_phase(const Scene& S, const std::vector<Pose>& kp, const Visibility& visible,
                     double cloud_spacing, LazyScanCells& lazy, std::uint64_t seed,
                     const Parallel& par, SimResult& R) {
  const SimParams& p = R.params;
  const Camera& cam = p.camera;
  const std::size_t K = kp.size();
  const auto t_ref = std::chrono::steady_clock::now();
  std::vector<V3> dense, normal;
  if (!S.is_cloud()) {
    dense = dense_samples(S.mesh, p.reference_spacing, seed, nullptr, par);
  } else {
    // A scan sparser than reference_spacing is sampled as a mesh is, area-uniform at
    // reference_spacing, over the cells of its points (ScanCells: the surface between the
    // samples, with no gaps); a denser scan is its own reference.
    const double ratio = cloud_spacing / p.reference_spacing;
    const std::size_t n = S.cloud.size();
    if (ratio * ratio < 1.5) {
      for (std::size_t i = 0; i < n; ++i) {
        dense.push_back(S.cloud.positions[i].cast<double>());
        normal.push_back(S.cloud.normals[i].cast<double>());
      }
    } else {
      const ScanCells& cells = scan_cells(lazy, S.cloud, cloud_spacing, par);
      // samples per unit area: 1 / reference_spacing^2, at most 256 per spacing^2
      const double rho = std::min(1.0 / (p.reference_spacing * p.reference_spacing),
                                  256.0 / (cloud_spacing * cloud_spacing));
      // The draws cover each cell's disc, so their count bounds the samples (the mesh's guard in
      // dense_samples counts 20 million samples; a cell's disc is several times its area).
      double total = 0;
      for (std::size_t i = 0; i < n; ++i) total += rho * kPi * cells.reach(i) * cells.reach(i);
      if (total > 2e8)
        throw ParameterError("reference spacing too small for this scan: " +
                             std::to_string(static_cast<long long>(total)) +
                             " draws (at most 200 million)");
      std::vector<std::vector<V3>> at(n);
      par.for_range(n, 64, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
          if (!cells.has_cell(i)) {  // no cell (see ScanCells::has_cell): the point itself
            at[i].push_back(S.cloud.positions[i].cast<double>());
            continue;
          }
          Rng r(stream_seed(seed, kReference, i, 3));
          const double draws = rho * kPi * cells.reach(i) * cells.reach(i);
          const auto m =
              static_cast<std::size_t>(draws) + (r.uniform() < draws - std::floor(draws));
          V3 x;
          for (std::size_t c = 0; c < m; ++c)
            if (cells.draw(i, r, x)) at[i].push_back(x);
        }
      });
      for (std::size_t i = 0; i < n; ++i)
        for (const V3& x : at[i]) {
          dense.push_back(x);
          normal.push_back(S.cloud.normals[i].cast<double>());
        }
    }
  }
  std::vector<std::uint8_t> vis(dense.size(), 0);
  par.for_range(dense.size(), 1024, [&](std::size_t b, std::size_t e) {
    // neighbouring samples are usually seen by the same keyframe: try it first
    std::size_t last = 0;
    for (std::size_t i = b; i < e; ++i)
      for (std::size_t j = 0; j < K; ++j) {
        const std::size_t k = j == 0 ? last : (j <= last ? j - 1 : j);
        const Projection pr = project(cam, kp[k], dense[i], p.min_depth, p.max_depth);
        if (pr.ok && visible(k, dense[i], normal.empty() ? V3::Zero() : normal[i], pr)) {
          vis[i] = 1;
          last = k;
          break;
        }
      }
  });
  for (std::size_t i = 0; i < dense.size(); ++i) {
    R.reference_full.positions.push_back(dense[i].cast<float>());
    if (vis[i]) R.reference.positions.push_back(dense[i].cast<float>());
  }
  R.stats.seconds_reference =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ref).count();
}

}  // namespace slampost::sim::detail
