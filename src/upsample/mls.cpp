#include "slampost/upsample/mls.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "fit.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/core/random.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"
#include "voxel_grid.hpp"

namespace slampost::upsample {

namespace {

using namespace detail;
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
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
  if (p.min_neighbors < 3)
    throw ParameterError("a fit needs at least 3 neighbours (min_neighbors " +
                         std::to_string(p.min_neighbors) + ")");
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

/// Fit counts into r (integer sums: the same for any thread count and chunking).
void count_fits(const huge_vector<Fit>& fits, const Parallel& par, MlsResult& r) {
  std::atomic<std::size_t> fitted{0}, poly{0}, unfitted{0}, degenerate{0}, failed{0};
  par.for_range(fits.size(), 8192, [&](std::size_t b, std::size_t e) {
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

/// Random-uniform-density: the samples one fit asks for (PCL's count, may be <= 0).
long long rud_count(const MlsParams& p, const Fit& f) {
  return static_cast<long long>(
      std::floor(p.point_density / 2.0 / static_cast<double>(f.neighbors)));
}

/// How many outputs there will be, before thinning: per input point (offsets, a prefix sum), or
/// per voxel of the dilated grid (plus the unfitted points kept unchanged).
struct OutputPlan {
  std::vector<std::uint64_t> offsets;               ///< methods other than voxel-grid dilation
  std::vector<std::pair<float, float>> plane_grid;  ///< sample-local-plane
  VoxelGrid vg;                                     ///< voxel-grid dilation
  std::size_t total = 0;
};

OutputPlan plan_outputs(const PointCloud& cloud, const huge_vector<Fit>& fits, const MlsParams& p,
                        MlsResult& r) {
  OutputPlan o;
  const std::size_t n = cloud.size();
  const bool keep_unfitted = p.unfitted == Unfitted::Keep;
  if (p.method == Method::SampleLocalPlane)
    o.plane_grid = local_plane_grid(p.upsampling_radius, p.upsampling_step);
  if (p.method != Method::VoxelGridDilation) {
    o.offsets.assign(n + 1, 0);
    p.parallel.for_range(n, 8192, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        const Fit& f = fits[i];
        std::uint64_t c = 0;
        if (!f.valid())
          c = keep_unfitted ? 1 : 0;
        else if (p.method == Method::None)
          c = 1;
        else if (p.method == Method::SampleLocalPlane)
          c = o.plane_grid.size();
        else
          c = static_cast<std::uint64_t>(std::max(1LL, rud_count(p, f)));
        o.offsets[i + 1] = c;
      }
    });
    for (std::size_t i = 0; i < n; ++i) o.offsets[i + 1] += o.offsets[i];
    o.total = o.offsets[n];
  } else if (n > 0) {
    dilated_voxels(cloud, p, o.vg, r);
    o.total = o.vg.keys.size();
    if (keep_unfitted)
      for (std::size_t i = 0; i < n; ++i) o.total += !fits[i].valid();
  }
  return o;
}

constexpr std::uint32_t kDead = UINT32_MAX;

struct Tally {
  std::size_t limited = 0, dropped = 0, dead = 0, kept_unfitted = 0;
};

/// The output slots: every slot in [0, kept) is written once, by the output it receives (after
/// the even thinning), or marked dead (dropped by a guard rail / a voxel without a fit) and
/// compacted away after.
struct Slots {
  const PointCloud& cloud;
  Thinning thin;
  bool normals;
  std::vector<Eigen::Vector3f> pos, nrm;
  std::vector<std::uint32_t> src;
  std::vector<float> curv;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  Eigen::Vector3f lof, hif;
  bool check_bounds;

  Slots(const PointCloud& c, std::size_t total, std::size_t kept, bool with_normals, double margin)
      : cloud(c), thin{total, kept}, normals(with_normals), check_bounds(std::isfinite(margin)) {
    resize_huge(pos, kept);
    resize_huge(src, kept);
    if (normals) {
      resize_huge(nrm, kept);
      resize_huge(curv, kept);
    }
    if (!c.empty()) {
      lo = hi = c.positions[0].cast<double>();
      for (const auto& q : c.positions) {
        lo = lo.cwiseMin(q.cast<double>());
        hi = hi.cwiseMax(q.cast<double>());
      }
      lo.array() -= margin;
      hi.array() += margin;
    }
    lof = lo.cast<float>();
    hif = hi.cast<float>();
  }
  void put(Tally& t, std::size_t j, const Projected& pr, std::uint32_t source, double curvature) {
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
  }
  void put_dead(Tally& t, std::size_t j) {
    std::size_t slot;
    if (!thin.dest(j, slot)) return;
    src[slot] = kDead;
    ++t.dead;
  }
  void put_unchanged(Tally& t, std::size_t j, std::size_t i) {
    std::size_t slot;
    if (!thin.dest(j, slot)) return;
    pos[slot] = cloud.positions[i];
    src[slot] = static_cast<std::uint32_t>(i);
    if (normals) {
      nrm[slot] = Eigen::Vector3f::Zero();
      curv[slot] = 0.0f;
    }
    ++t.kept_unfitted;
  }
};

constexpr std::size_t kBlock = 1024;

/// The outputs of one input point's fit (method none, sample-local-plane,
/// random-uniform-density), from output number j on.
void sample_point(const MlsParams& p, const OutputPlan& o, const Fit& f, std::size_t i,
                  double max_height, Slots& out, Tally& t) {
  const int order = p.order;
  const auto nc = static_cast<std::uint32_t>(coeff_count(order));
  const PointCloud& cloud = out.cloud;
  std::size_t j = o.offsets[i];
  const auto source = static_cast<std::uint32_t>(i);
  const bool normals = out.normals;
  // The point itself projected onto its fit (method none; random-uniform-density when the
  // density asks for no sample), or a sample (u, v) of the fit's plane.
  auto at_self = [&] {
    bool lim = false;
    out.put(t, j,
            project_query(f, order, p.projection, nc, cloud.positions[i].cast<double>(), max_height,
                          lim),
            source, f.curvature);
    t.limited += lim;
  };
  auto at = [&](double u, double v, bool poly) {
    bool lim = false;
    const Projected pr = poly
                             ? limit(f, simple_poly(f, order, u, v, normals), u, v, max_height, lim)
                             : onto_plane(f, u, v);
    t.limited += lim;
    out.put(t, j++, pr, source, f.curvature);
  };
  if (p.method == Method::None) return at_self();
  if (p.method == Method::SampleLocalPlane) {
    const bool poly = f.state == FitState::Polynomial;
    for (const auto& [u, v] : o.plane_grid) at(u, v, poly);
    return;
  }
  const long long want = rud_count(p, f);
  if (want <= 0) return at_self();
  Rng rng(Rng(p.seed ^ 0x5DEECE66Dull).next() + Rng::kGolden * (i + 1));
  const double R = p.search_radius, half = R / 2.0, lim2 = R * R / 4.0;
  const bool poly = order > 1 && f.state == FitState::Polynomial && f.neighbors >= 5 * nc;
  for (long long added = 0; added < want;) {
    const double u = (2.0 * rng.uniform() - 1.0) * half, v = (2.0 * rng.uniform() - 1.0) * half;
    if (u * u + v * v > lim2) continue;
    at(u, v, poly);
    ++added;
  }
}

/// Every input point's outputs, in blocks of input points (one tally per block).
std::vector<Tally> sample_points(const huge_vector<Fit>& fits, const MlsParams& p,
                                 const OutputPlan& o, double max_height, Slots& out) {
  const std::size_t n = fits.size();
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<Tally> tallies(blocks);
  p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
    for (std::size_t blk = b0; blk < b1; ++blk) {
      Tally& t = tallies[blk];
      const std::size_t e = std::min(n, (blk + 1) * kBlock);
      for (std::size_t i = blk * kBlock; i < e; ++i) {
        if (o.offsets[i + 1] == o.offsets[i]) continue;
        if (!fits[i].valid())
          out.put_unchanged(t, o.offsets[i], i);
        else
          sample_point(p, o, fits[i], i, max_height, out, t);
      }
    }
  });
  return tallies;
}

/// Voxel-grid dilation: every voxel corner projected onto the fit of its nearest input point
/// (from the grid where it can prove it, else from a kd-tree built only when needed), then the
/// unfitted points kept unchanged.
std::vector<Tally> sample_voxels(const huge_vector<Fit>& fits, const MlsParams& p,
                                 const OutputPlan& o, double max_height,
                                 const std::pair<Eigen::Vector3d, Eigen::Vector3d>& bounds,
                                 Slots& out) {
  const PointCloud& cloud = out.cloud;
  const std::size_t n = cloud.size();
  const VoxelGrid& vg = o.vg;
  const std::size_t nv = vg.keys.size();
  const std::size_t blocks = (nv + kBlock - 1) / kBlock;
  std::vector<Tally> tallies(blocks);
  std::vector<std::uint32_t> nearest;
  resize_huge(nearest, nv);
  std::vector<char> unresolved(blocks, 0);
  // Corners lie within about (iterations + 1) voxels of a point: cells of that size keep
  // the 27-cell candidate block small and prove most nearest points.
  const auto& [glo, ghi] = bounds;
  const double h = std::max(p.voxel_size * (p.dilation_iterations + 1), 1e-9 * (ghi - glo).norm());
  const search::CellGrid near_grid(std::span<const Eigen::Vector3f>(cloud.positions), h,
                                   std::max<std::size_t>(8 * n, std::size_t{1} << 22), glo, ghi,
                                   p.parallel);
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
  const int order = p.order;
  const auto nc = static_cast<std::uint32_t>(coeff_count(order));
  p.parallel.for_range(blocks, 1, [&](std::size_t b0, std::size_t b1) {
    for (std::size_t blk = b0; blk < b1; ++blk) {
      Tally& t = tallies[blk];
      for (std::size_t k = blk * kBlock; k < std::min(nv, (blk + 1) * kBlock); ++k) {
        const std::uint32_t nn = nearest[k];
        const Fit& f = fits[nn];
        if (!f.valid()) {
          out.put_dead(t, k);
          continue;
        }
        bool lim = false;
        out.put(t, k,
                project_point(f, order, p.projection, 5 * nc, vg.corner(vg.keys[k]).cast<double>(),
                              max_height, lim),
                nn, f.curvature);
        t.limited += lim;
      }
    }
  });
  if (p.unfitted == Unfitted::Keep) {
    tallies.emplace_back();
    std::size_t j = nv;
    for (std::size_t i = 0; i < n; ++i)
      if (!fits[i].valid()) out.put_unchanged(tallies.back(), j++, i);
  }
  return tallies;
}

/// The tallies into r; the dead slots compacted away. Returns the number of outputs.
std::size_t compact(const std::vector<Tally>& tallies, std::size_t kept, Slots& out, MlsResult& r) {
  std::size_t dead = 0;
  for (const Tally& t : tallies) {
    r.height_limited += t.limited;
    r.dropped_outside_bounds += t.dropped;
    r.kept_unfitted += t.kept_unfitted;
    dead += t.dead;
  }
  if (dead == 0) return kept;
  std::size_t m = 0;
  for (std::size_t s = 0; s < kept; ++s) {
    if (out.src[s] == kDead) continue;
    out.pos[m] = out.pos[s];
    out.src[m] = out.src[s];
    if (out.normals) {
      out.nrm[m] = out.nrm[s];
      out.curv[m] = out.curv[s];
    }
    ++m;
  }
  out.pos.resize(m);
  out.src.resize(m);
  if (out.normals) {
    out.nrm.resize(m);
    out.curv.resize(m);
  }
  return m;
}

/// The output cloud: attributes and lists of each source point, positions/normals from the fits.
void build_cloud(const PointCloud& cloud, Slots& out, std::size_t m, MlsResult& r) {
  PointCloud& o = r.cloud;
  o.positions = std::move(out.pos);
  r.source = std::move(out.src);
  if (cloud.has_colors()) {
    resize_huge(o.colors, m);
    for (std::size_t s = 0; s < m; ++s) o.colors[s] = cloud.colors[r.source[s]];
  }
  for (const Attribute& a : cloud.attributes) {
    if (out.normals && a.name == "curvature") continue;
    Attribute b2{a.name, a.type, {}};
    resize_huge(b2.values, m);
    for (std::size_t s = 0; s < m; ++s) b2.values[s] = a.values[r.source[s]];
    o.attributes.push_back(std::move(b2));
  }
  for (const IndexList& l : cloud.lists) {
    IndexList b2{l.name, {0}, {}};
    b2.offsets.reserve(m + 1);
    for (std::size_t s = 0; s < m; ++s) b2.push_back(l.of(r.source[s]));
    o.lists.push_back(std::move(b2));
  }
  if (out.normals) {
    o.normals = std::move(out.nrm);
    Attribute c{"curvature", ScalarType::Float32, {}};
    resize_huge(c.values, m);
    for (std::size_t s = 0; s < m; ++s) c.values[s] = out.curv[s];
    o.attributes.push_back(std::move(c));
  }
}

}  // namespace

std::size_t sample_local_plane_count(double upsampling_radius, double step) {
  return local_plane_grid(upsampling_radius, step).size();
}

/// Above this many points a search radius covering the whole cloud is refused (quadratic work).
constexpr std::size_t kMaxWholeCloudNeighbourhoods = 5000;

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
  if (n > UINT32_MAX - 1) throw ParameterError("mls: more than 2^32 - 2 input points");

  // 1. Fit every input point. Cells a little wider than R: every candidate within R (under
  //    either radius rule) lies in the 27-cell block around the query's cell.
  const auto pts = std::span<const Eigen::Vector3f>(cloud.positions);
  const auto bounds = search::robust_bounds(pts, 0.001, p.parallel);
  // A radius beyond the cloud makes every neighbourhood the whole cloud: n^2 work for nothing a
  // smaller radius would not give (44 s for 50,000 points at 1e9).
  if (const double extent = (bounds.second - bounds.first).norm();
      n > kMaxWholeCloudNeighbourhoods && R >= extent) {
    char msg[320];
    std::snprintf(msg, sizeof msg,
                  "search radius %g is at least the cloud's extent (%g, the diagonal of its "
                  "0.1-99.9 %% box): every "
                  "neighbourhood would be the whole cloud of %zu points; give a few times the "
                  "spacing (e.g. 4x)",
                  R, extent, n);
    throw ParameterError(msg);
  }
  const search::CellGrid grid(pts, R * (1 + 1e-5),
                              std::max<std::size_t>(8 * n, std::size_t{1} << 22), bounds.first,
                              bounds.second, p.parallel);
  const huge_vector<Fit> fits = fit_all(grid, n, p, p.order);
  count_fits(fits, p.parallel, r);
  r.seconds.fit = since(t0);
  const auto t1 = Clock::now();

  // 2. How many outputs, the limit, the even thinning beyond it.
  const OutputPlan plan = plan_outputs(cloud, fits, p, r);
  const std::size_t kept = checked_limit(plan.total, p, std::string(to_string(p.method)).c_str());
  r.capped = plan.total - kept;

  // 3. The outputs, 4. compacted, 5. as a cloud.
  Slots out(cloud, plan.total, kept, p.compute_normals, r.bounds_margin);
  std::vector<Tally> tallies;
  if (p.method != Method::VoxelGridDilation)
    tallies = sample_points(fits, p, plan, r.max_height, out);
  else if (n > 0)
    tallies = sample_voxels(fits, p, plan, r.max_height, bounds, out);
  const std::size_t m = compact(tallies, kept, out, r);
  build_cloud(cloud, out, m, r);
  r.seconds.upsample = since(t1);
  r.seconds.total = since(t0);
  return r;
}

}  // namespace slampost::upsample
