// The study's projective correspondences (metrics/projective.hpp, docs/METRICS.md).
#include "slampost/metrics/projective.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>

#include "median.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::metrics {

namespace {

using V3 = Eigen::Vector3d;
constexpr float kInf = std::numeric_limits<float>::infinity();
/// A disc's half-width in pixels is capped here (a reference point a few focal lengths of its
/// spacing from the camera would otherwise cover the image).
constexpr double kMaxSplatPixels = 64.0;

using detail::median_of;

void check(bool ok, const std::string& what) {
  if (!ok) throw ParameterError("projective correspondences: " + what);
}

/// Points (the map's or the reference's) binned in a coarse grid (about 64 a cell), so that a
/// keyframe projects only the cells its view frustum may hold. Culling is conservative (a cell's
/// bounding sphere against the frustum's planes): every point that projects into the image is still
/// tried.
struct MapCells {
  std::vector<std::uint32_t> order;  ///< point indices, cell by cell (ascending within a cell)
  std::vector<Eigen::Vector3f> pts;  ///< the points in that order (read in sequence)
  std::vector<std::uint32_t> start;  ///< cell c holds order[start[c] .. start[c + 1])
  std::vector<V3> centre;            ///< of each non-empty cell's box
  double radius = 0;                 ///< half the diagonal of a cell
};

MapCells bin_points(const std::vector<Eigen::Vector3f>& pts) {
  MapCells m;
  Eigen::Vector3f bmin = Eigen::Vector3f::Zero(), bmax = Eigen::Vector3f::Zero();
  if (!pts.empty()) bmin = bmax = pts[0];
  for (const Eigen::Vector3f& q : pts) bmin = bmin.cwiseMin(q), bmax = bmax.cwiseMax(q);
  const V3 lo = bmin.cast<double>(), ext = (bmax - bmin).cast<double>();
  const double n = static_cast<double>(std::max<std::size_t>(pts.size(), 1));
  const double vol = std::max(ext.prod(), 1e-300);
  // Cubic cells, about 64 points each, at most 2^15 cells along the box's longest side.
  double side = std::cbrt(vol * 64.0 / n);
  side = std::max({side, ext.maxCoeff() / 32768.0, 1e-300});
  if (!(side > 0) || !std::isfinite(side)) side = std::max(ext.maxCoeff(), 1.0);
  std::array<std::size_t, 3> dims{};
  for (int a = 0; a < 3; ++a)
    dims[a] = std::min<std::size_t>(32768, static_cast<std::size_t>(ext[a] / side) + 1);
  // Many cells of a flat or thin box are empty: keep the occupied ones only (sorted keys).
  std::vector<std::pair<std::uint64_t, std::uint32_t>> key(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const V3 q = pts[i].cast<double>() - lo;
    std::uint64_t k = 0;
    for (int a = 2; a >= 0; --a) {
      const auto c =
          std::min<std::size_t>(dims[a] - 1, static_cast<std::size_t>(std::max(0.0, q[a] / side)));
      k = k * dims[a] + c;
    }
    key[i] = {k, static_cast<std::uint32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  m.order.resize(key.size());
  m.pts.resize(key.size());
  for (std::size_t i = 0; i < key.size(); ++i) {
    m.order[i] = key[i].second;
    m.pts[i] = pts[key[i].second];
    if (i == 0 || key[i].first != key[i - 1].first) {
      m.start.push_back(static_cast<std::uint32_t>(i));
      std::uint64_t k = key[i].first;
      V3 c;
      for (int a = 0; a < 3; ++a) {
        c[a] = lo[a] + (static_cast<double>(k % dims[a]) + 0.5) * side;
        k /= dims[a];
      }
      m.centre.push_back(c);
    }
  }
  m.start.push_back(static_cast<std::uint32_t>(key.size()));
  m.radius = 0.5 * std::sqrt(3.0) * side * (1 + 1e-9);
  return m;
}

/// The frustum's five planes (near z = 0 and the image's four borders) in camera coordinates,
/// as unit normals pointing inside.
std::array<V3, 5> frustum_planes(const PinholeCamera& c) {
  return {V3(0, 0, 1), V3(c.fx, 0, c.cx).normalized(), V3(-c.fx, 0, c.width - c.cx).normalized(),
          V3(0, c.fy, c.cy).normalized(), V3(0, -c.fy, c.height - c.cy).normalized()};
}

/// Side of the tiles of a depth image's maximum (the hidden-cell cull).
constexpr int kTile = 32;

/// The largest finite depth of each kTile x kTile tile (-inf where none is finite).
void tile_maxima(const float* depth, int W, int H, std::vector<float>& out) {
  const int tw = (W + kTile - 1) / kTile, th = (H + kTile - 1) / kTile;
  out.assign(static_cast<std::size_t>(tw) * th, -kInf);
  for (int j = 0; j < H; ++j) {
    const float* row = depth + static_cast<std::size_t>(j) * W;
    float* t = out.data() + static_cast<std::size_t>(j / kTile) * tw;
    for (int i = 0; i < W; ++i)
      if (row[i] < kInf) t[i / kTile] = std::max(t[i / kTile], row[i]);
  }
}

/// Each point's tangent plane normal: the least-variance direction of it and its 11 nearest
/// other points (unit; zero when they span no plane).
std::vector<Eigen::Vector3f> plane_normals(const std::vector<Eigen::Vector3f>& pts,
                                           const Parallel& par) {
  std::vector<Eigen::Vector3f> normals(pts.size(), Eigen::Vector3f::Zero());
  if (pts.size() < 3) return normals;
  PointCloud cloud;
  cloud.positions = pts;
  const search::KdTree tree(cloud);
  const search::KnnResult nn =
      search::knn_self(tree, std::min<std::size_t>(11, pts.size() - 1), {true, par});
  par.for_range(pts.size(), 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const auto row = nn.row_indices(i);
      V3 mean = pts[i].cast<double>();
      for (auto j : row) mean += pts[j].cast<double>();
      mean /= static_cast<double>(row.size() + 1);
      Eigen::Matrix3d cov =
          (pts[i].cast<double>() - mean) * (pts[i].cast<double>() - mean).transpose();
      for (auto j : row) {
        const V3 d = pts[j].cast<double>() - mean;
        cov += d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      if (es.eigenvalues()(1) > 0) normals[i] = es.eigenvectors().col(0).cast<float>();
    }
  });
  return normals;
}

}  // namespace

struct ProjectiveReference::Impl {
  ProjectiveParams params;
  std::vector<Eigen::Matrix3d> world_to_cam;
  std::vector<V3> centre;
  double spacing = 0, radius = 0, diagonal = 0;
  /// The depth images of every keyframe, one after the other, when kept (huge pages: the
  /// matching reads them at scattered pixels, and 4 KiB pages made it wait on the TLB).
  std::vector<float, HugeAllocator<float>> cache;
  float* image(std::size_t k) { return cache.data() + k * pixels(); }
  const float* image(std::size_t k) const { return cache.data() + k * pixels(); }
  std::vector<std::vector<float>> tiles;  ///< tile_maxima of each cached image
  MapCells cells;                         ///< the reference points, binned
  std::vector<Eigen::Vector3f> normals;   ///< of the reference points, in cells.pts order

  std::size_t pixels() const {
    return static_cast<std::size_t>(params.camera.width) *
           static_cast<std::size_t>(params.camera.height);
  }

  /// Keyframe k's depth image: every reference point a disc facing the camera.
  void splat(std::size_t k, float* depth) const {
    const PinholeCamera& cam = params.camera;
    std::fill(depth, depth + pixels(), kInf);
    const Eigen::Matrix3d& Rt = world_to_cam[k];
    const V3& c = centre[k];
    const std::array<V3, 5> planes = frustum_planes(cam);
    for (std::size_t cell = 0; cell < cells.centre.size(); ++cell) {
      // A disc reaches `radius` past its point: so does the cull.
      const V3 cc = Rt * (cells.centre[cell] - c);
      bool outside = false;
      for (const V3& pl : planes) outside = outside || pl.dot(cc) < -(cells.radius + radius);
      if (outside) continue;
      for (std::uint32_t o = cells.start[cell]; o < cells.start[cell + 1]; ++o)
        splat_point(cells.pts[o], normals[o], Rt, c, depth);
    }
  }

  /// One reference point's disc into the depth image: the disc of `radius` about q on its
  /// tangent plane (normal n). A pixel gets the depth where its centre's ray meets the disc; the
  /// pixel q falls in gets q's own depth.
  void splat_point(const Eigen::Vector3f& q, const Eigen::Vector3f& n, const Eigen::Matrix3d& Rt,
                   const V3& c, float* depth) const {
    const PinholeCamera& cam = params.camera;
    const int W = cam.width, H = cam.height;
    const V3 pc = Rt * (q.cast<double>() - c);
    const double z = pc.z();
    if (!(z > 0)) return;
    const double u = cam.fx * pc.x() / z + cam.cx, v = cam.fy * pc.y() / z + cam.cy;
    // The disc's image lies within ru, rv of (u, v): a point pc + d of it (|d| <= radius) is
    // d_x z - pc_x d_z over its depth (>= z - radius) times z away along u, so at most
    // fx radius (1 + |pc_x| / z) / (z - radius).
    const double zn = z - radius;
    const double ru =
        zn > 0 ? std::min(cam.fx * radius * (1 + std::abs(pc.x()) / z) / zn, kMaxSplatPixels)
               : kMaxSplatPixels;
    const double rv =
        zn > 0 ? std::min(cam.fy * radius * (1 + std::abs(pc.y()) / z) / zn, kMaxSplatPixels)
               : kMaxSplatPixels;
    // Also false for a NaN or a far-off projection (z near 0).
    if (!(u + ru >= 0 && u - ru < W && v + rv >= 0 && v - rv < H)) return;
    const V3 nc = Rt * n.cast<double>();
    const double np = nc.dot(pc), r2 = radius * radius;
    // Where pixel (i, j)'s ray meets the disc, or a negative depth when it misses it.
    auto hit = [&](int i, int j) {
      const V3 ray((i + 0.5 - cam.cx) / cam.fx, (j + 0.5 - cam.cy) / cam.fy, 1.0);
      const double nr = nc.dot(ray);
      if (!(std::abs(nr) > 1e-12)) return -1.0;  // along the plane (or no normal)
      const double t = np / nr;
      return t > 0 && (t * ray - pc).squaredNorm() <= r2 ? t : -1.0;
    };
    if (u >= 0 && u < W && v >= 0 && v < H) {
      const int i = static_cast<int>(u), j = static_cast<int>(v);
      const double t = hit(i, j);
      float& d = depth[static_cast<std::size_t>(j) * W + static_cast<std::size_t>(i)];
      d = std::min(d, static_cast<float>(t > 0 ? t : z));
    }
    const int i0 = std::max(0, static_cast<int>(std::ceil(u - ru - 0.5)));
    const int i1 = std::min(W - 1, static_cast<int>(std::floor(u + ru - 0.5)));
    const int j0 = std::max(0, static_cast<int>(std::ceil(v - rv - 0.5)));
    const int j1 = std::min(H - 1, static_cast<int>(std::floor(v + rv - 0.5)));
    const double nn = nc.squaredNorm();
    for (int j = j0; j <= j1; ++j) {
      float* row = depth + static_cast<std::size_t>(j) * W;
      int a = i0, b = i1;
      // A unit normal: the disc's chord on this row, [lo, hi] in u. Pixel centres well inside
      // it meet the disc (only the depth is computed, as hit() computes it); the rest are tested.
      double lo = 1, hi = 0;
      if (nn > 0.5) row_span(nc, pc, j, a, b, lo, hi);
      const double ry = (j + 0.5 - cam.cy) / cam.fy;
      for (int i = a; i <= b; ++i) {
        const double cu = i + 0.5;
        double t;
        if (cu > lo + 0.01 && cu < hi - 0.01) {
          const V3 ray((cu - cam.cx) / cam.fx, ry, 1.0);
          const double nr = nc.dot(ray);
          t = std::abs(nr) > 1e-12 ? np / nr : -1.0;
        } else {
          t = hit(i, j);  // the ray t (rx, ry, 1) meets n . x = n . pc at depth t
        }
        if (t > 0) row[i] = std::min(row[i], static_cast<float>(t));
      }
    }
  }

  /// Narrows [a, b] to the columns (and one more on either side) whose ray on row j can meet the
  /// disc of `radius` about pc with unit normal nc: the disc's plane and the plane of the row's
  /// rays meet in a line L; the disc's chord on L projects to [lo, hi] in u. Leaves [a, b] (and
  /// lo > hi) when the chord reaches behind the camera; empties it when L misses the disc.
  void row_span(const V3& nc, const V3& pc, int j, int& a, int& b, double& lo, double& hi) const {
    const PinholeCamera& cam = params.camera;
    const V3 m(0, cam.fy, cam.cy - (j + 0.5));  // the row's plane through the centre: m . x = 0
    const V3 mt = m - m.dot(nc) * nc;           // in the disc's plane, across L
    const double mt2 = mt.squaredNorm();
    if (!(mt2 > 1e-24)) return;  // the disc's plane is the row's plane
    const double mp = m.dot(pc), h2 = mp * mp / mt2;
    if (h2 > radius * radius) {  // L passes farther than the radius from pc
      a = 1, b = 0;
      return;
    }
    const V3 foot = pc - (mp / mt2) * mt;
    const V3 d = nc.cross(mt).normalized() * std::sqrt(radius * radius - h2);
    const V3 e0 = foot - d, e1 = foot + d;
    if (!(e0.z() > 0 && e1.z() > 0)) return;
    const double u0 = cam.fx * e0.x() / e0.z() + cam.cx, u1 = cam.fx * e1.x() / e1.z() + cam.cx;
    lo = std::min(u0, u1), hi = std::max(u0, u1);
    a = std::max(a, static_cast<int>(std::floor(lo - 0.5)));
    b = std::min(b, static_cast<int>(std::ceil(hi - 0.5)));
  }
};

ProjectiveReference::ProjectiveReference(const std::vector<Eigen::Vector3f>& reference,
                                         const Trajectory& keyframes,
                                         const ProjectiveParams& params)
    : impl_(std::make_unique<Impl>()) {
  const std::string cam = camera_problem(params.camera);
  check(cam.empty(), cam);
  check(params.depth_tolerance >= 0 && std::isfinite(params.depth_tolerance),
        "depth_tolerance must be a finite number >= 0");
  check(params.splat_radius > 0 && std::isfinite(params.splat_radius),
        "splat_radius must be a finite number > 0");
  check(params.reference_spacing >= 0 && std::isfinite(params.reference_spacing),
        "reference_spacing must be a finite number >= 0 (0: the reference's median spacing)");
  if (reference.empty()) throw InputError("projective correspondences: the reference is empty");
  if (reference.size() > UINT32_MAX)
    throw ParameterError("projective correspondences: more than 2^32 reference points");
  if (keyframes.empty())
    throw InputError("projective correspondences need the keyframe poses (none given)");
  Impl& I = *impl_;
  I.params = params;

  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    I.world_to_cam.push_back(keyframes.orientations[k].toRotationMatrix().transpose());
    I.centre.push_back(keyframes.positions[k]);
  }
  PointCloud rc;
  rc.positions = reference;
  I.diagonal = bounding_box(rc).diagonal();
  I.spacing = params.reference_spacing > 0 ? params.reference_spacing
                                           : search::compute_spacing(rc, params.parallel).median;
  if (!(I.spacing > 0))
    throw InputError(
        "projective correspondences: the reference's points have no spacing (all at one "
        "position); give reference_spacing");
  I.radius = params.splat_radius * I.spacing;
  I.cells = bin_points(reference);
  I.normals = plane_normals(I.cells.pts, params.parallel);
  const std::size_t K = keyframes.size();
  if (K * I.pixels() * sizeof(float) <= params.max_cache_bytes) {
    I.cache.resize(K * I.pixels());
    I.tiles.resize(K);
    params.parallel.for_range(K, 1, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) {
        I.splat(k, I.image(k));
        tile_maxima(I.image(k), params.camera.width, params.camera.height, I.tiles[k]);
      }
    });
  }
}

ProjectiveReference::~ProjectiveReference() = default;
ProjectiveReference::ProjectiveReference(ProjectiveReference&&) noexcept = default;
ProjectiveReference& ProjectiveReference::operator=(ProjectiveReference&&) noexcept = default;
double ProjectiveReference::spacing() const {
  return impl_->spacing;
}
bool ProjectiveReference::cached() const {
  return !impl_->cache.empty();
}

std::vector<float> ProjectiveReference::depth_image(std::size_t k) const {
  if (k >= impl_->centre.size()) throw ParameterError("depth_image: no such keyframe");
  if (cached()) return {impl_->image(k), impl_->image(k) + impl_->pixels()};
  std::vector<float> d(impl_->pixels());
  impl_->splat(k, d.data());
  return d;
}

namespace {

/// One keyframe's correspondences, in the order their pixels were first reached.
struct KeyframeMatches {
  /// |Dx|, |Dy|, |Dz|, |D| of each, D = ground truth - map point (float: for the medians; the
  /// sums below are of the double values).
  std::vector<std::array<float, 4>> abs;  ///< only when the medians are asked for
  std::size_t count = 0;                  ///< correspondences
  AxisFigures sum{}, sq{};                ///< in the order of the correspondences
};

/// Per-thread buffers, reused across keyframes and evaluations (fresh pages are slow).
struct Scratch {
  std::vector<float, HugeAllocator<float>> depth, best_z;
  std::vector<std::uint32_t> best_i, touched;
  std::vector<std::pair<std::uint32_t, std::uint32_t>>
      every;                 ///< (pixel, point), PixelMatch::Every
  std::vector<float> tiles;  ///< tile_maxima of `depth`
};

/// Map point i against keyframe (Rt, c): kept in its pixel when the reference is seen there and
/// the point is not hidden behind it; with PixelMatch::Nearest only while it is the nearest in
/// depth so far (ties: the lower index).
inline void try_point(const ProjectiveReference::Impl& I, const Eigen::Vector3f& q, std::uint32_t i,
                      const Eigen::Matrix3d& Rt, const V3& c, const float* depth, Scratch& s) {
  const PinholeCamera& cam = I.params.camera;
  const int W = cam.width, H = cam.height;
  const V3 pc = Rt * (q.cast<double>() - c);
  const double z = pc.z();
  if (!(z > 0)) return;
  const double u = cam.fx * pc.x() / z + cam.cx, v = cam.fy * pc.y() / z + cam.cy;
  if (!(u >= 0 && u < W && v >= 0 && v < H)) return;
  const std::size_t px = static_cast<std::size_t>(v) * W + static_cast<std::size_t>(u);
  const double dref = depth[px];
  if (!(dref < kInf && z <= dref * (1.0 + I.params.depth_tolerance)))
    return;  // no reference here, or hidden behind it
  const float zf = static_cast<float>(z);
  if (!(zf < kInf)) return;
  if (I.params.match == PixelMatch::Every) {
    s.every.emplace_back(static_cast<std::uint32_t>(px), i);
    return;
  }
  float& bz = s.best_z[px];
  if (bz == kInf) s.touched.push_back(static_cast<std::uint32_t>(px));
  if (zf < bz || (zf == bz && i < s.best_i[px])) {
    bz = zf;
    s.best_i[px] = i;
  }
}

/// The correspondences of the pixels reached, in the order they were first reached; the
/// buffers are left clean for the next keyframe.
void emit_matches(const ProjectiveReference::Impl& I, const PointCloud& map, std::size_t k,
                  const float* depth, Scratch& s, KeyframeMatches& out,
                  std::vector<std::atomic<std::uint8_t>>& matched) {
  const PinholeCamera& cam = I.params.camera;
  const std::size_t W = static_cast<std::size_t>(cam.width);
  const Eigen::Matrix3d R = I.world_to_cam[k].transpose();
  const V3& c = I.centre[k];
  const bool medians = I.params.medians;
  const bool every = I.params.match == PixelMatch::Every;
  const std::size_t n = every ? s.every.size() : s.touched.size();
  if (medians) out.abs.reserve(n);
  out.count = n;
  for (std::size_t q = 0; q < n; ++q) {
    const std::uint32_t px = every ? s.every[q].first : s.touched[q];
    const std::uint32_t i = every ? s.every[q].second : s.best_i[px];
    const double pu = static_cast<double>(px % W) + 0.5, pv = static_cast<double>(px / W) + 0.5;
    const V3 ray((pu - cam.cx) / cam.fx, (pv - cam.cy) / cam.fy, 1.0);
    const V3 gt = c + R * (static_cast<double>(depth[px]) * ray);
    const V3 d = gt - map.positions[i].cast<double>();
    const double v[4] = {std::abs(d.x()), std::abs(d.y()), std::abs(d.z()), d.norm()};
    std::array<float, 4> f;
    for (int a = 0; a < 4; ++a) {
      out.sum[a] += v[a];
      out.sq[a] += v[a] * v[a];
      f[a] = static_cast<float>(v[a]);
    }
    if (medians) out.abs.push_back(f);
    matched[i].store(1, std::memory_order_relaxed);  // the same value from any thread
    if (!every) s.best_z[px] = kInf;
  }
  s.every.clear();
  s.touched.clear();
}

/// True when no point of the ball (centre cc in camera coordinates, radius r) can be matched:
/// every tile its image can touch sees the reference nearer than the ball's nearest depth by
/// more than the tolerance, or sees none. Conservative: a ball it keeps may still match nothing.
bool hidden(const V3& cc, double r, const PinholeCamera& cam, const std::vector<float>& tiles,
            double tolerance) {
  const double z0 = cc.z() - r, z1 = cc.z() + r;
  if (!(z0 > 0)) return false;
  // x / z over the ball lies between the extremes at z0 and z1 of (x -+ r) / z.
  const double ulo = cam.cx + cam.fx * std::min((cc.x() - r) / z0, (cc.x() - r) / z1);
  const double uhi = cam.cx + cam.fx * std::max((cc.x() + r) / z0, (cc.x() + r) / z1);
  const double vlo = cam.cy + cam.fy * std::min((cc.y() - r) / z0, (cc.y() - r) / z1);
  const double vhi = cam.cy + cam.fy * std::max((cc.y() + r) / z0, (cc.y() + r) / z1);
  const int tw = (cam.width + kTile - 1) / kTile, th = (cam.height + kTile - 1) / kTile;
  const int i0 = std::max(0, static_cast<int>(std::floor(std::max(ulo, -1.0) / kTile)));
  const int i1 = std::min(tw - 1, static_cast<int>(std::floor(std::min(uhi, 1e9) / kTile)));
  const int j0 = std::max(0, static_cast<int>(std::floor(std::max(vlo, -1.0) / kTile)));
  const int j1 = std::min(th - 1, static_cast<int>(std::floor(std::min(vhi, 1e9) / kTile)));
  const double keep = 1.0 + tolerance;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      if (z0 <= static_cast<double>(tiles[static_cast<std::size_t>(j) * tw + i]) * keep)
        return false;
  return true;
}

void match_keyframe(const ProjectiveReference::Impl& I, const PointCloud& map,
                    const MapCells& cells, std::size_t k, const float* depth,
                    const std::vector<float>& tiles, Scratch& s, KeyframeMatches& out,
                    std::vector<std::atomic<std::uint8_t>>& matched) {
  if (s.best_z.size() != I.pixels()) {
    s.best_z.assign(I.pixels(), kInf);
    s.best_i.assign(I.pixels(), 0);
  }
  const Eigen::Matrix3d& Rt = I.world_to_cam[k];
  const V3& c = I.centre[k];
  s.touched.clear();
  const PinholeCamera& cam = I.params.camera;
  const std::array<V3, 5> planes = frustum_planes(cam);
  const std::size_t ncells = cells.centre.size();
  // The cells in view and not hidden behind the reference; their points in cell order.
  for (std::size_t cell = 0; cell < ncells; ++cell) {
    const V3 cc = Rt * (cells.centre[cell] - c);
    bool outside = false;
    for (const V3& pl : planes) outside = outside || pl.dot(cc) < -cells.radius;
    if (outside || hidden(cc, cells.radius, cam, tiles, I.params.depth_tolerance)) continue;
    for (std::uint32_t o = cells.start[cell]; o < cells.start[cell + 1]; ++o)
      try_point(I, cells.pts[o], cells.order[o], Rt, c, depth, s);
  }
  emit_matches(I, map, k, depth, s, out, matched);
}

}  // namespace

ProjectiveResult evaluate_projective(const PointCloud& map, const ProjectiveReference& reference,
                                     double diagonal) {
  const auto t0 = std::chrono::steady_clock::now();
  const ProjectiveReference::Impl& I = *reference.impl_;
  if (map.size() > UINT32_MAX)
    throw ParameterError("projective correspondences: more than 2^32 map points");
  ProjectiveResult r;
  r.keyframes = I.centre.size();
  r.match = I.params.match;
  r.map_points = map.size();
  r.reference_diagonal = diagonal > 0 ? diagonal : I.diagonal;
  const std::size_t K = I.centre.size();
  std::vector<KeyframeMatches> per(K);
  std::vector<std::atomic<std::uint8_t>> matched(map.size());  // zero: value-initialised
  if (!map.empty()) {
    const MapCells cells = bin_points(map.positions);
    I.params.parallel.for_range(K, 1, [&](std::size_t b, std::size_t e) {
      thread_local Scratch s;
      for (std::size_t k = b; k < e; ++k) {
        if (I.cache.empty()) {
          s.depth.resize(I.pixels());
          I.splat(k, s.depth.data());
          tile_maxima(s.depth.data(), I.params.camera.width, I.params.camera.height, s.tiles);
        }
        match_keyframe(I, map, cells, k, I.cache.empty() ? s.depth.data() : I.image(k),
                       I.cache.empty() ? s.tiles : I.tiles[k], s, per[k], matched);
      }
    });
  }
  AxisFigures sum{}, sq{};
  for (const KeyframeMatches& m : per) {
    r.correspondences += m.count;
    for (int a = 0; a < 4; ++a) sum[a] += m.sum[a], sq[a] += m.sq[a];
  }
  for (const auto& c : matched) r.matched_map_points += c.load(std::memory_order_relaxed);
  r.matched_share =
      map.empty() ? 0.0
                  : static_cast<double>(r.matched_map_points) / static_cast<double>(map.size());
  if (r.correspondences > 0) {
    const double n = static_cast<double>(r.correspondences);
    for (int a = 0; a < 4; ++a) {
      r.mean_abs[a] = sum[a] / n;
      r.rmse[a] = std::sqrt(sq[a] / n);
      r.deviation_pct[a] =
          r.reference_diagonal > 0 ? 100.0 * r.mean_abs[a] / r.reference_diagonal : 0.0;
    }
    // The medians, two axes at a time.
    auto median_axis = [&](int a) {
      std::vector<float> v;
      v.reserve(r.correspondences);
      for (const KeyframeMatches& m : per)
        for (const auto& f : m.abs) v.push_back(f[a]);
      r.median_abs[a] = median_of(std::move(v));
    };
    for (int a = 0; a < 4 && I.params.medians; a += 2)
      I.params.parallel.invoke([&] { median_axis(a); }, [&] { median_axis(a + 1); });
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace slampost::metrics
