#include "slampost/sim/scene.hpp"

#include <cmath>
#include <numbers>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/sim/shapes.hpp"

namespace slampost::sim {

using V3 = Eigen::Vector3d;

std::uint32_t SceneBuilder::vertex(const V3& p) {
  mesh_.vertices.positions.push_back(p.cast<float>());
  return static_cast<std::uint32_t>(mesh_.vertices.positions.size() - 1);
}

void SceneBuilder::quad(const V3& p0, const V3& p1, const V3& p2, const V3& p3, double texture) {
  const auto a = vertex(p0), b = vertex(p1), c = vertex(p2), d = vertex(p3);
  mesh_.triangles.push_back({a, b, c});
  mesh_.triangles.push_back({a, c, d});
  texture_.push_back(static_cast<float>(texture));
  texture_.push_back(static_cast<float>(texture));
}

void SceneBuilder::box(const V3& lo, const V3& hi, double texture, bool bottom) {
  const double x0 = lo.x(), y0 = lo.y(), z0 = lo.z(), x1 = hi.x(), y1 = hi.y(), z1 = hi.z();
  quad({x0, y0, z1}, {x1, y0, z1}, {x1, y1, z1}, {x0, y1, z1}, texture);  // top
  if (bottom) quad({x0, y0, z0}, {x0, y1, z0}, {x1, y1, z0}, {x1, y0, z0}, texture);
  quad({x0, y0, z0}, {x1, y0, z0}, {x1, y0, z1}, {x0, y0, z1}, texture);  // -y
  quad({x1, y1, z0}, {x0, y1, z0}, {x0, y1, z1}, {x1, y1, z1}, texture);  // +y
  quad({x0, y1, z0}, {x0, y0, z0}, {x0, y0, z1}, {x0, y1, z1}, texture);  // -x
  quad({x1, y0, z0}, {x1, y1, z0}, {x1, y1, z1}, {x1, y0, z1}, texture);  // +x
}

void SceneBuilder::cylinder(const V3& base, double r, double h, int segments, double texture) {
  const V3 top = base + V3(0, 0, h);
  for (int i = 0; i < segments; ++i) {
    const double a0 = 2 * std::numbers::pi * i / segments;
    const double a1 = 2 * std::numbers::pi * (i + 1) / segments;
    const V3 d0(r * std::cos(a0), r * std::sin(a0), 0), d1(r * std::cos(a1), r * std::sin(a1), 0);
    quad(base + d0, base + d1, top + d1, top + d0, texture);
    const auto c = vertex(top), p = vertex(top + d0), q = vertex(top + d1);
    mesh_.triangles.push_back({c, p, q});
    texture_.push_back(static_cast<float>(texture));
    const auto c2 = vertex(base), p2 = vertex(base + d1), q2 = vertex(base + d0);
    mesh_.triangles.push_back({c2, p2, q2});
    texture_.push_back(static_cast<float>(texture));
  }
}

void SceneBuilder::room(const V3& lo, const V3& hi, double floor_t, double wall_t,
                        double ceiling_t) {
  const double x0 = lo.x(), y0 = lo.y(), z0 = lo.z(), x1 = hi.x(), y1 = hi.y(), z1 = hi.z();
  quad({x0, y0, z0}, {x1, y0, z0}, {x1, y1, z0}, {x0, y1, z0}, floor_t);
  quad({x0, y0, z1}, {x0, y1, z1}, {x1, y1, z1}, {x1, y0, z1}, ceiling_t);
  quad({x0, y0, z0}, {x0, y0, z1}, {x1, y0, z1}, {x1, y0, z0}, wall_t);
  quad({x0, y1, z0}, {x1, y1, z0}, {x1, y1, z1}, {x0, y1, z1}, wall_t);
  quad({x0, y0, z0}, {x0, y1, z0}, {x0, y1, z1}, {x0, y0, z1}, wall_t);
  quad({x1, y0, z0}, {x1, y0, z1}, {x1, y1, z1}, {x1, y1, z0}, wall_t);
}

Scene SceneBuilder::finish(std::string name) {
  Scene s;
  s.name = std::move(name);
  s.mesh = std::move(mesh_);
  s.texture = std::move(texture_);
  mesh_ = {};
  texture_.clear();
  return s;
}

std::string_view to_string(SceneKind k) {
  switch (k) {
    case SceneKind::Office:
      return "office";
    case SceneKind::Corridor:
      return "corridor";
    case SceneKind::Street:
      return "street";
    case SceneKind::Lab:
      return "lab";
  }
  return "?";
}

SceneKind scene_kind_from_string(std::string_view s) {
  if (s == "office") return SceneKind::Office;
  if (s == "corridor") return SceneKind::Corridor;
  if (s == "street") return SceneKind::Street;
  if (s == "lab") return SceneKind::Lab;
  throw ParameterError("unknown scene '" + std::string(s) +
                       "' (allowed: office, corridor, street, lab)");
}

namespace {

/// The texture weight of SimParams::obstacles: as plain as the walls.
constexpr double kPlainObstacle = 0.15;

/// A poster/notice board/picture: a thin textured plate in front of the wall.
void wall_plate_x(SceneBuilder& b, double x, double dir, double y0, double y1, double z0, double z1,
                  double tex) {
  const double xx = x + dir * 0.01;
  b.quad({xx, y0, z0}, {xx, y1, z0}, {xx, y1, z1}, {xx, y0, z1}, tex);
}
void wall_plate_y(SceneBuilder& b, double y, double dir, double x0, double x1, double z0, double z1,
                  double tex) {
  const double yy = y + dir * 0.01;
  b.quad({x0, yy, z0}, {x1, yy, z0}, {x1, yy, z1}, {x0, yy, z1}, tex);
}

void books_row(SceneBuilder& b, Rng& rng, double x0, double x1, double y0, double depth, double z0,
               double max_h) {
  double x = x0;
  while (x < x1 - 0.03) {
    const double w = 0.02 + 0.04 * rng.uniform();
    const double h = max_h * (0.6 + 0.4 * rng.uniform());
    if (rng.uniform() < 0.85) b.box({x, y0, z0}, {std::min(x + w, x1), y0 + depth, z0 + h}, 1.0);
    x += w + 0.003;
  }
}

void desk(SceneBuilder& b, const V3& lo, const V3& hi, double top_tex) {
  const double t = 0.03, leg = 0.05;
  b.box({lo.x(), lo.y(), hi.z() - t}, hi, top_tex);
  for (int i = 0; i < 4; ++i) {
    const double x = (i & 1) ? hi.x() - leg : lo.x(), y = (i & 2) ? hi.y() - leg : lo.y();
    b.box({x, y, lo.z()}, {x + leg, y + leg, hi.z() - t}, 0.3, false);
  }
}

void monitor(SceneBuilder& b, const V3& base, double facing_y, double w, double h) {
  // stand, screen (a dark screen shows some reflections and the bezel edge: texture 0.5)
  b.box({base.x() - 0.1, base.y() - 0.08, base.z()},
        {base.x() + 0.1, base.y() + 0.08, base.z() + 0.01}, 0.5);
  b.box({base.x() - 0.02, base.y() - 0.02, base.z()},
        {base.x() + 0.02, base.y() + 0.02, base.z() + 0.12}, 0.4);
  const double d = 0.04;
  const double y0 = facing_y > 0 ? base.y() - d / 2 : base.y() - d / 2;
  b.box({base.x() - w / 2, y0, base.z() + 0.12}, {base.x() + w / 2, y0 + d, base.z() + 0.12 + h},
        0.6);
}

Scene office(std::uint64_t seed, bool obstacles) {
  Rng rng(seed ^ 0x0FF1CEull);
  SceneBuilder b;
  const double L = 6.0, W = 5.0, H = 2.8;
  b.room({0, 0, 0}, {L, W, H}, 0.35, 0.15, 0.08);
  // posters and pictures on the walls
  for (int i = 0; i < 4; ++i) {
    const double x = 0.6 + i * 1.4 + 0.3 * rng.uniform();
    wall_plate_y(b, 0.0, 1, x, x + 0.6 + 0.3 * rng.uniform(), 1.2, 1.9, 1.0);
    if (i < 3) wall_plate_y(b, W, -1, x, x + 0.7, 1.1, 1.8, 1.0);
  }
  wall_plate_x(b, 0.0, 1, 1.5, 3.2, 0.9, 2.0, 0.8);  // whiteboard
  wall_plate_x(b, L, -1, 2.0, 2.8, 1.3, 1.9, 1.0);
  // door and radiator
  wall_plate_x(b, L, -1, 0.4, 1.3, 0.0, 2.05, 0.5);
  b.box({2.0, 0.02, 0.15}, {3.6, 0.12, 0.75}, 0.7);
  // the desk block in the middle (two desks facing each other)
  const double cx = 3.0 + 0.1 * (rng.uniform() - 0.5), cy = 2.5 + 0.1 * (rng.uniform() - 0.5);
  desk(b, {cx - 0.8, cy - 0.8, 0}, {cx + 0.8, cy, 0.75}, 0.6);
  desk(b, {cx - 0.8, cy, 0}, {cx + 0.8, cy + 0.8, 0.75}, 0.6);
  const double zt = 0.75;
  // a plain fabric divider between the facing desks: the camera looks over it, and a straight
  // line across the desk block meets it
  if (obstacles) b.box({cx - 0.8, cy - 0.015, zt}, {cx + 0.8, cy + 0.015, 1.3}, kPlainObstacle);
  for (int s = -1; s <= 1; s += 2) {
    const double y = cy + s * 0.55;
    monitor(b, {cx - 0.35, y, zt}, -s, 0.5, 0.32);
    monitor(b, {cx + 0.35, y, zt}, -s, 0.5, 0.32);
    b.box({cx - 0.25, cy + s * 0.25 - 0.07, zt}, {cx + 0.2, cy + s * 0.25 + 0.08, zt + 0.025}, 1.0);
    // papers, a book pile, a mug, a phone
    b.quad({cx + 0.35, cy + s * 0.2 - 0.15, zt + 0.001},
           {cx + 0.56, cy + s * 0.2 - 0.15, zt + 0.001},
           {cx + 0.56, cy + s * 0.2 + 0.15, zt + 0.001},
           {cx + 0.35, cy + s * 0.2 + 0.15, zt + 0.001}, 1.0);
    double z = zt;
    for (int k = 0; k < 2 + static_cast<int>(rng.uniform() * 3); ++k) {
      const double hh = 0.02 + 0.03 * rng.uniform();
      b.box({cx - 0.7, cy + s * 0.2 - 0.12, z}, {cx - 0.45, cy + s * 0.2 + 0.05, z + hh}, 1.0);
      z += hh;
    }
    b.cylinder({cx + 0.65, cy + s * 0.35, zt}, 0.04, 0.1, 12, 0.8);
    // chair
    const double chy = cy + s * 1.15;
    b.box({cx - 0.25, chy - 0.25, 0.42}, {cx + 0.25, chy + 0.25, 0.48}, 0.4);
    b.box({cx - 0.25, chy + s * 0.2, 0.48}, {cx + 0.25, chy + s * 0.25, 1.0}, 0.4);
    b.cylinder({cx, chy, 0.0}, 0.03, 0.42, 8, 0.3);
  }
  // shelf against the +y wall with books
  const double sx0 = 0.3 + 0.3 * rng.uniform(), sx1 = sx0 + 1.6;
  b.box({sx0, W - 0.4, 0}, {sx0 + 0.03, W, 1.9}, 0.5);
  b.box({sx1 - 0.03, W - 0.4, 0}, {sx1, W, 1.9}, 0.5);
  for (int k = 0; k < 5; ++k) {
    const double z = 0.05 + k * 0.45;
    b.box({sx0 + 0.03, W - 0.4, z}, {sx1 - 0.03, W, z + 0.025}, 0.5);
    if (k < 4) books_row(b, rng, sx0 + 0.05, sx1 - 0.05, W - 0.35, 0.3, z + 0.025, 0.35);
  }
  // a cabinet with binders and a plant pot
  b.box({L - 0.55, W - 1.8, 0}, {L - 0.05, W - 0.6, 0.8}, 0.5);
  for (double y = W - 1.75; y < W - 0.7; y += 0.06 + 0.03 * rng.uniform())  // binders
    b.box({L - 0.5, y, 0.8}, {L - 0.2, y + 0.05, 0.8 + 0.25 + 0.05 * rng.uniform()}, 1.0);
  b.cylinder({0.5, 0.5, 0}, 0.18, 0.35, 16, 0.6);
  b.cylinder({0.5, 0.5, 0.35}, 0.25, 0.6, 10, 0.9);
  return b.finish("office");
}

Scene corridor(std::uint64_t seed, bool obstacles) {
  Rng rng(seed ^ 0xC0441D0Full);
  SceneBuilder b;
  const double L = 16.0, W = 2.4, H = 2.8;
  b.room({0, 0, 0}, {L, W, H}, 0.4, 0.2, 0.1);
  // ceiling lights and floor skirting
  for (double x = 1.0; x < L - 0.5; x += 2.0 + 0.5 * rng.uniform())
    b.box({x, W / 2 - 0.15, H - 0.05}, {x + 1.2, W / 2 + 0.15, H}, 0.8, true);
  b.box({0, 0, 0}, {L, 0.015, 0.08}, 0.6);
  b.box({0, W - 0.015, 0}, {L, W, 0.08}, 0.6);
  for (int side = 0; side < 2; ++side) {
    const double y = side ? W : 0.0, dir = side ? -1.0 : 1.0;
    double x = 0.5 + 2.0 * rng.uniform();
    while (x < L - 1.5) {
      const double r = rng.uniform();
      if (r < 0.55) {  // a door with frame and handle
        const double w = 0.9 + 0.2 * rng.uniform();
        wall_plate_y(b, y, dir, x, x + w, 0.0, 2.05, 0.45);
        const double f0 = side ? y - 0.05 : y, f1 = side ? y : y + 0.05;
        b.box({x - 0.06, f0, 0}, {x, f1, 2.12}, 0.9);
        b.box({x + w, f0, 0}, {x + w + 0.06, f1, 2.12}, 0.9);
        b.box({x - 0.06, f0, 2.05}, {x + w + 0.06, f1, 2.12}, 0.9);
        const double h0 = side ? y - 0.07 : y + 0.02, h1 = side ? y - 0.02 : y + 0.07;
        b.box({x + w - 0.18, h0, 1.0}, {x + w - 0.06, h1, 1.04}, 1.0);
        wall_plate_y(b, y, dir, x + w + 0.15, x + w + 0.3, 1.4, 1.55, 1.0);  // door sign
        x += w + 0.8 + 1.5 * rng.uniform();
      } else if (r < 0.85) {  // a notice board with posters
        const double w = 0.8 + 0.8 * rng.uniform();
        wall_plate_y(b, y, dir, x, x + w, 1.0, 1.9, 1.0);
        x += w + 0.5 + rng.uniform();
      } else {  // a fire extinguisher or a bin
        const double yy = side ? y - 0.15 : y + 0.15;
        b.cylinder({x + 0.2, yy, 0.0}, 0.1 + 0.1 * rng.uniform(), 0.4 + 0.3 * rng.uniform(), 12,
                   0.8);
        x += 0.8 + rng.uniform();
      }
    }
  }
  // a stack of boxes against the +y wall, 1.2 m deep: the walker steps round it
  if (obstacles)
    b.box({detail::kCorridorBoxX0, W - 1.2, 0}, {detail::kCorridorBoxX1, W, 1.6}, kPlainObstacle);
  // end walls: a window / a door
  wall_plate_x(b, 0.0, 1, 0.4, W - 0.4, 0.9, 2.3, 0.9);
  wall_plate_x(b, L, -1, 0.6, W - 0.6, 0.0, 2.1, 0.6);
  return b.finish("corridor");
}

Scene street(std::uint64_t seed, bool obstacles) {
  Rng rng(seed ^ 0x57EE7ull);
  SceneBuilder b;
  const double L = 40.0;
  // road (asphalt), sidewalks (curb boxes)
  b.quad({-5, -4, 0}, {L + 5, -4, 0}, {L + 5, 4, 0}, {-5, 4, 0}, 0.35);
  b.box({-5, -8, 0}, {L + 5, -4, 0.15}, 0.5, false);
  b.box({-5, 4, 0}, {L + 5, 8, 0.15}, 0.5, false);
  // lane markings
  for (double x = -4; x < L + 4; x += 6)
    b.quad({x, -0.06, 0.002}, {x + 3, -0.06, 0.002}, {x + 3, 0.06, 0.002}, {x, 0.06, 0.002}, 1.0);
  for (int side = 0; side < 2; ++side) {
    const double s = side ? 1.0 : -1.0;
    // facades
    double x = -5.0;
    while (x < L + 5) {
      const double w = 6 + 6 * rng.uniform(), h = 8 + 7 * rng.uniform();
      // the facade and a 1 m roof ledge (the rest of the building is never seen from the road)
      const double fy = s * 8.0, z0 = 0.15, z1 = 0.15 + h;
      b.quad({x, fy, z0}, {x + w, fy, z0}, {x + w, fy, z1}, {x, fy, z1}, 0.45);
      b.quad({x, fy, z1}, {x + w, fy, z1}, {x + w, fy + s, z1}, {x, fy + s, z1}, 0.3);
      const double face = s * 8.0 - s * 0.01;
      for (double wz = 1.2; wz < h - 1.0; wz += 2.8)
        for (double wx = x + 0.8; wx < x + w - 1.4; wx += 2.0)
          wall_plate_y(b, face + s * 0.01, -s, wx, wx + 1.1, wz, wz + 1.4, 1.0);
      // shop sign / door at street level
      wall_plate_y(b, face + s * 0.01, -s, x + 1.0, x + std::min(w - 1.0, 3.0), 0.15, 2.4, 0.8);
      x += w;
    }
    // parked cars along the curb
    double cx = -3.0 + 4.0 * rng.uniform();
    while (cx < L + 3) {
      if (rng.uniform() < 0.75) {
        const double len = 3.8 + 0.8 * rng.uniform(), wid = 1.7 + 0.2 * rng.uniform();
        const double yc = s * (4.0 - 0.2 - wid / 2 - 0.1 * rng.uniform());
        b.box({cx, yc - wid / 2, 0.3}, {cx + len, yc + wid / 2, 0.95}, 0.8);
        b.box({cx + 0.25 * len, yc - wid / 2 + 0.1, 0.95},
              {cx + 0.8 * len, yc + wid / 2 - 0.1, 1.45}, 0.9);
        for (int wheel = 0; wheel < 4; ++wheel) {
          const double wx = cx + ((wheel & 1) ? len - 0.7 : 0.4);
          const double wy = yc + ((wheel & 2) ? wid / 2 - 0.25 : -wid / 2);
          b.box({wx, wy, 0}, {wx + 0.3, wy + 0.25, 0.3}, 0.7);
        }
        cx += len + 0.8 + 1.5 * rng.uniform();
      } else {
        cx += 5.0;
      }
    }
    // a van double-parked in the right lane: the car overtakes it
    if (obstacles && side == 0)
      b.box({detail::kStreetVanX0, -1.9, 0.3}, {detail::kStreetVanX1, -0.8, 2.3}, kPlainObstacle);
    // poles (street lights, signs) on the sidewalk
    for (double px = 2.0 + 3.0 * rng.uniform(); px < L; px += 7.0 + 4.0 * rng.uniform()) {
      b.cylinder({px, s * 4.5, 0.15}, 0.07, 5.0 + 2.0 * rng.uniform(), 8, 0.7);
      if (rng.uniform() < 0.5)
        b.box({px - 0.3, s * 4.5 - 0.02, 2.2}, {px + 0.3, s * 4.5 + 0.02, 2.8}, 1.0);
    }
  }
  return b.finish("street");
}

Scene lab(std::uint64_t seed, bool obstacles) {
  Rng rng(seed ^ 0x1AB0ull);
  SceneBuilder b;
  const double L = 7.0, W = 6.0, H = 3.2;
  b.room({0, 0, 0}, {L, W, H}, 0.4, 0.2, 0.1);
  // a printed marker mat on the floor, a whiteboard, posters, a door
  b.quad({2.5, 2.0, 0.002}, {4.5, 2.0, 0.002}, {4.5, 4.0, 0.002}, {2.5, 4.0, 0.002}, 1.0);
  wall_plate_x(b, 0.0, 1, 1.5, 4.0, 0.9, 2.1, 0.8);
  wall_plate_y(b, 0.0, 1, 1.0, 2.0, 1.2, 2.0, 1.0);
  wall_plate_y(b, 0.0, 1, 4.5, 5.5, 1.2, 2.0, 1.0);
  wall_plate_y(b, W, -1, 2.5, 3.5, 0.0, 2.1, 0.5);
  wall_plate_x(b, L, -1, 1.0, 2.0, 1.1, 1.9, 1.0);
  // tables along the walls with equipment
  desk(b, {0.8, W - 1.0, 0}, {3.0, W - 0.2, 0.8}, 0.6);
  desk(b, {L - 1.0, 2.5, 0}, {L - 0.2, 5.0, 0.8}, 0.6);
  for (int k = 0; k < 6; ++k) {
    const double x = 0.9 + 0.35 * k + 0.05 * rng.uniform();
    b.box({x, W - 0.8, 0.8}, {x + 0.25, W - 0.45, 0.8 + 0.1 + 0.25 * rng.uniform()}, 0.9);
  }
  monitor(b, {L - 0.6, 3.0, 0.8}, -1, 0.5, 0.3);
  // crates and boxes stacked on the floor (obstacles, textured prints)
  for (int k = 0; k < 7; ++k) {
    const double x = 0.4 + 0.7 * k + 0.2 * rng.uniform(), y = 0.3 + 0.3 * rng.uniform();
    const double h = 0.3 + 0.5 * rng.uniform();
    b.box({x, y, 0}, {x + 0.5, y + 0.5, h}, 0.9);
    if (rng.uniform() < 0.5) b.box({x + 0.1, y + 0.1, h}, {x + 0.4, y + 0.4, h + 0.3}, 0.9);
  }
  // a safety-net frame pole and a shelf
  for (int k = 0; k < 4; ++k)
    b.cylinder({1.2 + 4.6 * (k & 1), 1.2 + 3.6 * (k >> 1), 0}, 0.04, H, 8, 0.6);
  b.box({0.05, 0.5, 0}, {0.45, 1.3, 1.8}, 0.7);
  // two plain stacks of foam blocks inside the figure of eight's loops (like EuRoC's room): the
  // quadrotor flies round them, so a straight line across a loop meets one
  for (int s = -1; s <= 1 && obstacles; s += 2)
    b.box({3.5 + s * 1.15 - 0.15, 2.85, 0}, {3.5 + s * 1.15 + 0.15, 3.15, 2.0}, kPlainObstacle);
  return b.finish("lab");
}

}  // namespace

Scene make_scene(SceneKind kind, std::uint64_t layout_seed, bool obstacles) {
  switch (kind) {
    case SceneKind::Office:
      return office(layout_seed, obstacles);
    case SceneKind::Corridor:
      return corridor(layout_seed, obstacles);
    case SceneKind::Street:
      return street(layout_seed, obstacles);
    case SceneKind::Lab:
      return lab(layout_seed, obstacles);
  }
  throw ParameterError("unknown scene kind");
}

Scene load_scene(const std::filesystem::path& path, double texture, const Parallel& parallel) {
  io::MeshData d = io::read_mesh(path, io::ReadOptions{io::CloudFormat::Auto, parallel});
  Scene s;
  s.name = path.filename().string();
  if (d.mesh.vertices.empty()) throw InputError(path.string() + ": scene has no points");
  if (d.mesh.triangles.empty()) {
    s.cloud.positions = std::move(d.mesh.vertices.positions);
    if (d.mesh.vertices.has_normals()) {
      s.cloud.normals = std::move(d.mesh.vertices.normals);
      s.normals_source = "file";
    }
    s.cloud_texture = texture;
    return s;
  }
  s.mesh.vertices.positions = std::move(d.mesh.vertices.positions);
  s.mesh.triangles = std::move(d.mesh.triangles);
  s.texture.assign(s.mesh.triangles.size(), static_cast<float>(texture));
  return s;
}

}  // namespace slampost::sim
