#pragma once
/// @file point_cloud.hpp
/// Point cloud with contiguous per-attribute storage (structure of arrays).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace slampost {

/// Storage type of a scalar attribute as it was in (and will be written to) a file.
enum class ScalarType : std::uint8_t {
  Int8,
  UInt8,
  Int16,
  UInt16,
  Int32,
  UInt32,
  Int64,
  UInt64,
  Float32,
  Float64
};
std::string_view to_string(ScalarType t);
std::size_t size_of(ScalarType t);

/// A named per-point scalar (observation count, label, intensity, curvature, ...).
/// Values are held as double, which is exact for every type up to 32-bit integers and float;
/// 64-bit integers above 2^53 lose precision.
struct Attribute {
  std::string name;
  ScalarType type = ScalarType::Float32;
  std::vector<double> values;
};

using Color = std::array<std::uint8_t, 3>;

/// A named per-point list of indices (CSR): point i's entries are
/// values[offsets[i] .. offsets[i + 1]). The one in use is "keyframes": every keyframe that
/// observed the point, as indices into the map's keyframe trajectory (in its order), ascending,
/// each once (ORB-SLAM's MapPoint::GetObservations(), a COLMAP track, a stella_vslam landmark's
/// observers). A PLY file holds it as a vertex list property (`property list uchar uint
/// keyframes`).
struct IndexList {
  std::string name;
  std::vector<std::uint32_t> offsets{0};  ///< size() + 1 entries, non-decreasing, from 0
  std::vector<std::uint32_t> values;

  std::size_t points() const { return offsets.empty() ? 0 : offsets.size() - 1; }
  std::span<const std::uint32_t> of(std::size_t i) const {
    return {values.data() + offsets[i], values.data() + offsets[i + 1]};
  }
  /// Appends one point's list.
  void push_back(std::span<const std::uint32_t> entries);
};

/// A point cloud. positions is the only mandatory attribute; colors and normals are either
/// empty or have exactly positions.size() entries, as has every Attribute. Units are those of
/// the input (metres for metric maps, arbitrary for monocular SLAM maps).
struct PointCloud {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Color> colors;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Attribute> attributes;
  std::vector<IndexList> lists;

  std::size_t size() const { return positions.size(); }
  bool empty() const { return positions.empty(); }
  bool has_colors() const { return !colors.empty(); }
  bool has_normals() const { return !normals.empty(); }

  const Attribute* find_attribute(std::string_view name) const;
  Attribute* find_attribute(std::string_view name);
  /// Adds (or returns the existing) attribute, sized to size() and filled with `fill`.
  /// The reference is invalidated by the next add_attribute (attributes is a vector).
  Attribute& add_attribute(std::string_view name, ScalarType type, double fill = 0.0);
  const IndexList* find_list(std::string_view name) const;

  /// Throws InputError when an attribute's or a list's length differs from size(), or a list's
  /// offsets are not a CSR over its values.
  void validate() const;

  /// The points at `indices`, in that order, with every attribute and list.
  PointCloud select(std::span<const std::uint32_t> indices) const;

  /// Removes points whose position (or normal, when present) is not finite, keeping order.
  /// Returns the number removed.
  std::size_t remove_non_finite();
};

struct BoundingBox {
  Eigen::Vector3f min = Eigen::Vector3f::Zero();
  Eigen::Vector3f max = Eigen::Vector3f::Zero();
  Eigen::Vector3f extent() const { return max - min; }
  /// Length of the diagonal, in the cloud's units (in double: a float norm of finite extents
  /// as large as 1e30 overflows).
  double diagonal() const { return extent().cast<double>().norm(); }
};

/// Axis-aligned bounding box; all zeros for an empty cloud.
BoundingBox bounding_box(const PointCloud& cloud);

/// A triangle mesh: vertices (with their attributes) and triangles as vertex indices.
/// Polygons with more than three vertices are fan-triangulated at load.
struct TriangleMesh {
  PointCloud vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

}  // namespace slampost
