#pragma once
// Internal: where a typed scalar field of a point record goes in a PointCloud (a PLY vertex
// property, a PCD field), and the one switch over those targets that the PLY and PCD readers
// share: a value at a time (ascii bodies, short binary files) or a column of rows at a time
// (binary bodies, the type switch outside the row loop).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "parse_util.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::io::detail {

/// The destination of a field. R, G, B: one colour channel (PLY); Rgb: the packed 0x00RRGGBB
/// colour of 4 bytes (PCD); Attr: an attribute of the cloud (its slot given beside); List: an
/// index list per point (PLY, read by the caller); Skip: not read.
enum class FieldTarget { Skip, X, Y, Z, NX, NY, NZ, R, G, B, Rgb, Attr, List };

/// The number of FieldTarget values (the size of a "seen" array indexed by them).
inline constexpr int kFieldTargets = static_cast<int>(FieldTarget::List) + 1;

/// A colour channel from value `v` of type `t`: floats are 0..1, integers 0..255; rounded,
/// clamped to 0..255, NaN gives 0.
inline std::uint8_t to_color(double v, ScalarType t) {
  if (t == ScalarType::Float32 || t == ScalarType::Float64) v *= 255.0;
  if (!(v == v)) return 0;
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 255.0)));
}

/// The colour of a packed 0x00RRGGBB value (PCD's rgb field).
inline Color unpack_rgb(std::uint32_t v) {
  return {static_cast<std::uint8_t>((v >> 16) & 0xff), static_cast<std::uint8_t>((v >> 8) & 0xff),
          static_cast<std::uint8_t>(v & 0xff)};
}

/// The 4 bytes at `p` as a uint32 (unaligned), byte-swapped when `swap`.
inline std::uint32_t raw_u32(const char* p, bool swap) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  if (swap) v = ((v & 0xff) << 24) | ((v & 0xff00) << 8) | ((v >> 8) & 0xff00) | (v >> 24);
  return v;
}

/// Value `v` (of the field's type `t`) of row `i` into `cloud` at `target`: positions and
/// normals as float, R/G/B by to_color, an attribute (slot `slot`) quantized to `t`. Rgb, List
/// and Skip write nothing (the caller reads those).
inline void put_field(PointCloud& cloud, std::size_t i, FieldTarget target, int slot, ScalarType t,
                      double v) {
  switch (target) {
    case FieldTarget::X:
      cloud.positions[i].x() = static_cast<float>(v);
      break;
    case FieldTarget::Y:
      cloud.positions[i].y() = static_cast<float>(v);
      break;
    case FieldTarget::Z:
      cloud.positions[i].z() = static_cast<float>(v);
      break;
    case FieldTarget::NX:
      cloud.normals[i].x() = static_cast<float>(v);
      break;
    case FieldTarget::NY:
      cloud.normals[i].y() = static_cast<float>(v);
      break;
    case FieldTarget::NZ:
      cloud.normals[i].z() = static_cast<float>(v);
      break;
    case FieldTarget::R:
      cloud.colors[i][0] = to_color(v, t);
      break;
    case FieldTarget::G:
      cloud.colors[i][1] = to_color(v, t);
      break;
    case FieldTarget::B:
      cloud.colors[i][2] = to_color(v, t);
      break;
    case FieldTarget::Attr:
      cloud.attributes[static_cast<std::size_t>(slot)].values[i] = quantize(v, t);
      break;
    case FieldTarget::Rgb:
    case FieldTarget::List:
    case FieldTarget::Skip:
      break;
  }
}

/// Rows [b, e) of one field of type `t` at `p`, `stride` bytes per row (unaligned,
/// byte-swapped when `swap`), into `cloud` at `target`: the same values as put_field, and Rgb
/// as the packed colour of the 4 raw bytes. Rows apart: each call writes only its own points.
inline void decode_field_column(PointCloud& cloud, FieldTarget target, int slot, ScalarType t,
                                const char* p, std::size_t stride, bool swap, std::size_t b,
                                std::size_t e) {
  auto each = [&](auto&& body) { for_each_scalar(p, stride, t, swap, b, e, body); };
  auto axis = [&](std::vector<Eigen::Vector3f>& v, int k) {
    decode_axis(p, stride, t, swap, b, e, v, k);
  };
  switch (target) {
    case FieldTarget::X:
      return axis(cloud.positions, 0);
    case FieldTarget::Y:
      return axis(cloud.positions, 1);
    case FieldTarget::Z:
      return axis(cloud.positions, 2);
    case FieldTarget::NX:
      return axis(cloud.normals, 0);
    case FieldTarget::NY:
      return axis(cloud.normals, 1);
    case FieldTarget::NZ:
      return axis(cloud.normals, 2);
    case FieldTarget::R:
      each([&](std::size_t i, double v) { cloud.colors[i][0] = to_color(v, t); });
      break;
    case FieldTarget::G:
      each([&](std::size_t i, double v) { cloud.colors[i][1] = to_color(v, t); });
      break;
    case FieldTarget::B:
      each([&](std::size_t i, double v) { cloud.colors[i][2] = to_color(v, t); });
      break;
    case FieldTarget::Rgb:
      for (std::size_t i = b; i < e; ++i)
        cloud.colors[i] = unpack_rgb(raw_u32(p + i * stride, swap));
      break;
    case FieldTarget::Attr: {
      auto& values = cloud.attributes[static_cast<std::size_t>(slot)].values;
      each([&](std::size_t i, double v) { values[i] = quantize(v, t); });
      break;
    }
    case FieldTarget::List:
    case FieldTarget::Skip:
      break;
  }
}

}  // namespace slampost::io::detail
