// Headless point-cloud renders: a depth-buffered splat rasteriser, the colour and scale bars,
// and PNG output through stb_image_write.
#include "slampost/render/render.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "overlay.hpp"
#include "slampost/core/error.hpp"

namespace slampost::render {

View view_from_string(const std::string& s) {
  if (s == "top") return View::Top;
  if (s == "front") return View::Front;
  if (s == "side") return View::Side;
  if (s == "perspective") return View::Perspective;
  throw ParameterError("unknown view '" + s + "' (allowed: top, front, side, perspective)");
}

const char* to_string(View v) {
  switch (v) {
    case View::Top:
      return "top";
    case View::Front:
      return "front";
    case View::Side:
      return "side";
    case View::Perspective:
      return "perspective";
  }
  return "?";
}

Rgb parse_color(const std::string& s) {
  static const std::pair<const char*, Rgb> names[] = {
      {"grey", {150, 150, 150}},  {"gray", {150, 150, 150}}, {"red", {220, 40, 40}},
      {"green", {40, 170, 60}},   {"blue", {40, 90, 220}},   {"black", {0, 0, 0}},
      {"orange", {240, 140, 20}}, {"purple", {140, 60, 170}}};
  for (const auto& [n, c] : names)
    if (s == n) return c;
  if (s.size() == 7 && s[0] == '#' &&
      s.find_first_not_of("0123456789abcdefABCDEF", 1) == std::string::npos) {
    const unsigned long v = std::stoul(s.substr(1), nullptr, 16);
    return {static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 8),
            static_cast<std::uint8_t>(v)};
  }
  throw ParameterError("unknown colour '" + s +
                       "' (allowed: grey, red, green, blue, black, orange, purple or #rrggbb)");
}

Rgb Image::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                         static_cast<std::size_t>(x)) *
                        3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

Rgb color_map(double t) {
  // Five stops of matplotlib's viridis (its published endpoints and quartiles), linear between.
  static const double stops[5][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  if (!(t >= 0)) t = 0;  // NaN too
  if (t > 1) t = 1;
  const double x = t * 4;
  const int i = std::min(3, static_cast<int>(x));
  const double f = x - i;
  Rgb c;
  for (int k = 0; k < 3; ++k)
    c[static_cast<std::size_t>(k)] =
        static_cast<std::uint8_t>(std::lround(stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  return c;
}

std::optional<Eigen::Vector2d> RenderResult::pixel_of(const Eigen::Vector3d& w) const {
  const Eigen::Vector3d p = rotation * (w - centre);
  if (orthographic)
    return Eigen::Vector2d(cx + p.x() / units_per_pixel, cy + p.y() / units_per_pixel);
  if (!(p.z() > 1e-12)) return std::nullopt;
  return Eigen::Vector2d(cx + focal * p.x() / p.z(), cy + focal * p.y() / p.z());
}

namespace {

void check(const RenderParams& p) {
  if (p.width < 16 || p.height < 16 || p.width > 8192 || p.height > 8192)
    throw ParameterError("render: the image must be 16..8192 pixels on each side");
  if (p.layers.empty()) throw ParameterError("render: give at least one cloud");
  for (const Layer& l : p.layers) {
    if (!l.cloud) throw ParameterError("render: a layer without a cloud");
    if (l.point_radius < -1 || l.point_radius > 32)
      throw ParameterError("render: point radius must be -1 (auto) or 0..32 pixels");
    if (l.color == ColorMode::Attribute && !l.cloud->find_attribute(l.attribute))
      throw InputError("render: the cloud has no attribute '" + l.attribute + "'");
  }
}

/// World -> camera rotation (rows: right, down, forward) of a view.
Eigen::Matrix3d view_rotation(View v) {
  Eigen::Vector3d f, up(0, 0, 1);
  switch (v) {
    case View::Top:
      f = {0, 0, -1};
      up = {0, 1, 0};
      break;
    case View::Front:
      f = {0, 1, 0};
      break;
    case View::Side:
      f = {1, 0, 0};
      break;
    case View::Perspective:
      f = -Eigen::Vector3d(1.0, -1.3, 0.9).normalized();
      break;
  }
  const Eigen::Vector3d right = f.cross(up).normalized(), down = f.cross(right);
  Eigen::Matrix3d R;
  R.row(0) = right;
  R.row(1) = down;
  R.row(2) = f;
  return R;
}

/// World -> the frame in which `up` is +z: rows the ground plane's axes (u, v) and up, a
/// signed permutation (exact in floating point).
Eigen::Matrix3d up_frame(UpAxis up) {
  const std::array<int, 2> uv = plane_axes(up);
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  M(0, uv[0]) = 1;
  M(1, uv[1]) = 1;
  M(2, up_index(up)) = up_sign(up);
  return M;
}

/// The camera fitted to the box [lo, hi] with a 5 % border.
void fit_camera(const RenderParams& p, bool bar, const Eigen::Vector3d& lo,
                const Eigen::Vector3d& hi, RenderResult& r) {
  r.rotation = view_rotation(p.view) * up_frame(p.up);
  // The colour bar takes the right-hand margin (when the image is wide enough).
  const int W =
      bar && p.width > 3 * detail::kColorBarMargin ? p.width - detail::kColorBarMargin : p.width;
  r.cx = 0.5 * W;
  r.cy = 0.5 * p.height;
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  if (p.view != View::Perspective) {
    r.orthographic = true;
    r.centre = c;
    double ex = 0, ey = 0;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d corner((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                   (k & 4) ? hi.z() : lo.z());
      const Eigen::Vector3d q = r.rotation * (corner - c);
      ex = std::max(ex, std::abs(q.x()));
      ey = std::max(ey, std::abs(q.y()));
    }
    r.units_per_pixel = std::max({2 * ex / (0.9 * W), 2 * ey / (0.9 * p.height), 1e-12});
    return;
  }
  r.orthographic = false;
  const double half_fov = 25.0 * 3.14159265358979323846 / 180.0;
  r.focal = 0.5 * p.height / std::tan(half_fov);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-9);
  const double aspect_fov = std::min(half_fov, std::atan(0.5 * W / r.focal));
  const double dist = 1.05 * radius / std::sin(aspect_fov);
  r.centre = c - r.rotation.row(2).transpose() * dist;
}

/// The view's box: per axis the 0.5 and 99.5 percentiles of the points (an evenly spaced sample
/// of at most 200,000), so that a few far outliers do not shrink the map to a dot; they are
/// clipped. The trajectory is added in full afterwards.
void robust_box(const RenderParams& p, std::size_t total, Eigen::Vector3d& lo,
                Eigen::Vector3d& hi) {
  const std::size_t step = std::max<std::size_t>(1, total / 200000);
  std::vector<double> v[3];
  std::size_t k = 0;
  for (const Layer& l : p.layers)
    for (std::size_t i = 0; i < l.cloud->size(); ++i, ++k)
      if (k % step == 0)
        for (int a = 0; a < 3; ++a) v[a].push_back(l.cloud->positions[i][a]);
  for (int a = 0; a < 3; ++a) {
    auto& x = v[a];
    const std::size_t n = x.size(), i0 = n / 200, i1 = n - 1 - n / 200;
    std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(i0), x.end());
    lo[a] = x[i0];
    std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(i1), x.end());
    hi[a] = x[i1];
  }
}

struct Splat {
  float x, y, depth;
  std::uint32_t layer, index;
  Rgb color;
  int radius;
  bool on_top;
};

}  // namespace

RenderResult render(const RenderParams& p) {
  check(p);
  RenderResult r;
  // The box of every point and the trajectory; the colour range of the mapped layers.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
  std::size_t total = 0;
  for (const Layer& l : p.layers) {
    const Attribute* a =
        l.color == ColorMode::Attribute ? l.cloud->find_attribute(l.attribute) : nullptr;
    for (std::size_t i = 0; i < l.cloud->size(); ++i) {
      if (l.color == ColorMode::Fixed) continue;
      const Eigen::Vector3d q = l.cloud->positions[i].cast<double>();
      const double v = a ? a->values[i] : height_of(q, p.up);
      if (std::isfinite(v)) {
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
      }
    }
    total += l.cloud->size();
  }
  if (total == 0) throw InputError("render: the clouds hold no point");
  robust_box(p, total, lo, hi);
  // The view frames the map: the trajectory widens it only within a quarter of the map's size
  // of its box (a 3.7 km KITTI loop past a mapped stretch would leave the map a smudge); the
  // rest of the path is drawn faintly where it crosses the image.
  const Eigen::Vector3d grow = Eigen::Vector3d::Constant(0.25 * (hi - lo).maxCoeff());
  const Eigen::Vector3d near_lo = lo - grow, near_hi = hi + grow;
  if (p.trajectory)
    for (const auto& c : p.trajectory->positions)
      if ((c.array() >= near_lo.array()).all() && (c.array() <= near_hi.array()).all()) {
        lo = lo.cwiseMin(c);
        hi = hi.cwiseMax(c);
      }
  const bool mapped = std::isfinite(vmin);
  r.value_min = mapped ? vmin : 0;
  r.value_max = mapped ? vmax : 0;
  fit_camera(p, p.color_bar && mapped, lo, hi, r);

  // Project every point (in parallel: each writes its own slot).
  std::vector<Splat> splats(total);
  std::size_t base = 0;
  for (std::uint32_t li = 0; li < p.layers.size(); ++li) {
    const Layer& l = p.layers[li];
    const Attribute* a =
        l.color == ColorMode::Attribute ? l.cloud->find_attribute(l.attribute) : nullptr;
    const int radius = l.point_radius >= 0 ? l.point_radius : (l.cloud->size() < 2000000 ? 1 : 0);
    const double span = r.value_max > r.value_min ? r.value_max - r.value_min : 1.0;
    p.parallel.for_range(l.cloud->size(), 4096, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        const Eigen::Vector3d q = l.cloud->positions[i].cast<double>();
        Splat& s = splats[base + i];
        s.layer = li;
        s.index = static_cast<std::uint32_t>(i);
        s.radius = radius;
        s.on_top = l.on_top;
        const Eigen::Vector3d c = r.rotation * (q - r.centre);
        const auto px = r.pixel_of(q);
        s.depth = static_cast<float>(c.z());
        if (!px || (!r.orthographic && !(c.z() > 1e-9))) {
          s.depth = std::numeric_limits<float>::infinity();
          s.x = s.y = -1e9f;
        } else {
          s.x = static_cast<float>(px->x());
          s.y = static_cast<float>(px->y());
        }
        s.color = l.color == ColorMode::Fixed
                      ? l.fixed
                      : color_map(((a ? a->values[i] : height_of(q, p.up)) - r.value_min) / span);
      }
    });
    base += l.cloud->size();
  }

  // Rasterise: rows in chunks, each chunk owns its rows; an on-top splat beats any other, then
  // the nearest splat wins, ties by order.
  const int W = p.width, H = p.height;
  r.image.width = W;
  r.image.height = H;
  r.image.rgb.assign(static_cast<std::size_t>(W) * static_cast<std::size_t>(H) * 3, 0);
  std::vector<float> zbuf(static_cast<std::size_t>(W) * static_cast<std::size_t>(H),
                          std::numeric_limits<float>::infinity());
  std::vector<std::uint32_t> owner(zbuf.size(), UINT32_MAX);
  const int threads = std::max(1, p.parallel.effective_threads());
  const auto grain = static_cast<std::size_t>(std::max(1, H / (4 * threads)));
  p.parallel.for_range(static_cast<std::size_t>(H), grain, [&](std::size_t yb, std::size_t ye) {
    const int y0 = static_cast<int>(yb), y1 = static_cast<int>(ye);
    for (std::uint32_t k = 0; k < splats.size(); ++k) {
      const Splat& s = splats[k];
      if (!std::isfinite(s.depth)) continue;
      const int sx = static_cast<int>(std::floor(s.x)), sy = static_cast<int>(std::floor(s.y));
      if (sy + s.radius < y0 || sy - s.radius >= y1) continue;
      for (int y = std::max(y0, sy - s.radius); y <= std::min(y1 - 1, sy + s.radius); ++y)
        for (int x = std::max(0, sx - s.radius); x <= std::min(W - 1, sx + s.radius); ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(W) +
                                static_cast<std::size_t>(x);
          const bool top = owner[i] != UINT32_MAX && splats[owner[i]].on_top;
          if (s.on_top != top ? s.on_top
                              : s.depth < zbuf[i] || (s.depth == zbuf[i] && k < owner[i])) {
            zbuf[i] = s.depth;
            owner[i] = k;
          }
        }
    }
  });
  std::vector<char> won(splats.size(), 0);
  for (std::size_t i = 0; i < owner.size(); ++i) {
    const Rgb c = owner[i] == UINT32_MAX ? p.background : splats[owner[i]].color;
    std::copy(c.begin(), c.end(), r.image.rgb.begin() + static_cast<std::ptrdiff_t>(3 * i));
    if (owner[i] != UINT32_MAX) won[owner[i]] = 1;
  }
  r.points_drawn = static_cast<std::size_t>(std::count(won.begin(), won.end(), 1));
  if (p.trajectory)
    detail::draw_trajectory(r, *p.trajectory, p.trajectory_color, p.background, near_lo, near_hi);
  if (p.color_bar && mapped) {
    std::string label = p.bar_label, units = p.bar_units;
    for (const Layer& l : p.layers)
      if (l.color != ColorMode::Fixed) {
        if (label.empty()) label = l.color == ColorMode::Height ? "height" : l.attribute;
        if (units.empty() && l.color == ColorMode::Height) units = p.units;
        break;
      }
    detail::draw_color_bar(r, units.empty() ? label : label + " (" + units + ")");
  }
  if (p.scale_bar && r.orthographic) detail::draw_scale_bar(r, p.units);
  return r;
}

}  // namespace slampost::render
