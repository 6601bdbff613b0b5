#pragma once
/// @file scene.hpp
/// Scenes with exact geometry for the map simulator: procedural triangle meshes (office, corridor,
/// street, lab room) or an external mesh/dense cloud. Units: metres, z up.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::sim {

/// A scene: a triangle mesh with a per-triangle texture weight in [0, 1] (the relative density
/// of image corners on that surface: 1 = posters, books, keyboards; 0.1 = a plain ceiling), or,
/// for an external scan without faces, a dense cloud (then `mesh` has no triangles and
/// `cloud_texture` is the weight of every point).
struct Scene {
  std::string name;
  TriangleMesh mesh;
  std::vector<float> texture;  ///< per triangle
  /// External dense cloud (only when mesh has no triangles). simulate() gives it normals when
  /// the file has none (normals_source says how) and culls back-facing points with them.
  PointCloud cloud;
  std::string normals_source;  ///< "file", "viewpoint" or "outward" (see estimate_cloud_normals)
  double cloud_texture = 0.5;
  bool is_cloud() const { return mesh.triangles.empty(); }
};

/// Builds scenes from quads, boxes and cylinders. Each primitive gets its own vertices, so its
/// outline edges are mesh boundary edges (the simulator treats them as image edges/corners).
class SceneBuilder {
 public:
  /// Quad p0-p1-p2-p3 (corners in order around the quad), two triangles.
  void quad(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
            const Eigen::Vector3d& p3, double texture);
  /// Axis-aligned box [lo, hi] with six faces (the bottom face omitted when `bottom` is false).
  void box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double texture,
           bool bottom = true);
  /// Closed vertical cylinder (side, top, bottom) with `segments` sides.
  void cylinder(const Eigen::Vector3d& base, double radius, double height, int segments,
                double texture);
  /// The inside of a room [lo, hi]: floor, ceiling and four walls.
  void room(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double floor_texture,
            double wall_texture, double ceiling_texture);
  Scene finish(std::string name);

 private:
  std::uint32_t vertex(const Eigen::Vector3d& p);
  TriangleMesh mesh_;
  std::vector<float> texture_;
};

/// The built-in procedural scenes. `layout_seed` varies object placement (deterministically).
enum class SceneKind { Office, Corridor, Street, Lab };
std::string_view to_string(SceneKind k);
/// "office", "corridor", "street", "lab"; throws ParameterError otherwise.
SceneKind scene_kind_from_string(std::string_view s);

/// Office room (6 x 5 x 2.8 m) with a desk block, monitors, keyboards, books, shelves, chairs
/// (like TUM fr2_desk); corridor (16 x 2.4 x 2.8 m) with doors, notice boards and lights (like
/// TUMindoor); street (a 40 m road with facades, windows, parked cars and poles, like Malaga);
/// lab room (7 x 6 x 3.2 m) with tables, crates and a whiteboard for a quadrotor flight.
/// `obstacles` adds the plain obstacles of SimParams::obstacles.
Scene make_scene(SceneKind kind, std::uint64_t layout_seed, bool obstacles = false);

/// Reads an external scene: a mesh (PLY/OFF with faces) or a dense cloud (PLY/PCD/XYZ, normals
/// kept when the file has them). Units are taken as metres. Throws InputError for an empty file.
/// `parallel`: the file's decoder.
Scene load_scene(const std::filesystem::path& path, double texture = 0.5,
                 const Parallel& parallel = {});

}  // namespace slampost::sim
