#pragma once
/// @file render.hpp
/// Headless renders of point clouds (issue 18): points splatted into a depth buffer, coloured by
/// height, by a per-point attribute or by a fixed colour per cloud, several clouds overlaid, the
/// trajectory as a polyline, a colour bar and (orthographic views) a scale bar in the cloud's
/// units. No display and no GPU: a CPU rasteriser over the points, written to PNG with
/// stb_image_write.
///
/// Views, with up = RenderParams::up (+z by default, as in the simulator and after alignment to
/// TUM or EuRoC ground truth; -y for KITTI's camera frame). Written here for +z; for another up
/// axis, x and y are the ground plane's axes (plane_axes(up)) and z is up:
///  - Top: orthographic, looking down -z (x to the right, y up the image);
///  - Front: orthographic, looking along +y (x to the right, z up);
///  - Side: orthographic, looking along +x (seen from the -x side: -y to the right, z up);
///  - Perspective: 50 degree vertical field of view from above one corner of the box, looking at
///    its centre, far enough that the whole box fits.
/// Every view is fitted, with a 5 % border, to the box of the layers' points between their 0.5 and
/// 99.5 percentiles per axis (a few far outliers are clipped instead of shrinking the map to a
/// dot) and of the whole trajectory.
///
/// Deterministic: each pixel keeps the splat nearest to the camera, ties broken by (layer,
/// point index); rows are split among threads and every thread writes only its own rows, so the
/// image is the same for any thread count.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost::render {

using Rgb = std::array<std::uint8_t, 3>;

enum class View { Top, Front, Side, Perspective };
/// "top", "front", "side", "perspective"; ParameterError otherwise.
View view_from_string(const std::string& s);
const char* to_string(View v);

enum class ColorMode {
  Height,     ///< the height (along RenderParams::up) through the colour map, over the range of
              ///< all Height/Attribute layers
  Attribute,  ///< a per-point attribute (Layer::attribute) through the colour map
  Fixed,      ///< Layer::fixed
};

struct Layer {
  const PointCloud* cloud = nullptr;
  ColorMode color = ColorMode::Height;
  std::string attribute;  ///< ColorMode::Attribute: its name (InputError when missing)
  Rgb fixed{128, 128, 128};
  /// Splat half-width in pixels (a square of 2 r + 1 pixels); -1: 1 for clouds of under 2,000,000
  /// points, else 0 (one pixel).
  int point_radius = -1;
  /// Drawn over every layer without it, whatever the depth (depth-tested among such layers):
  /// a subset of another layer's points (removed points over the raw map) stays visible.
  bool on_top = false;
};

struct RenderParams {
  UpAxis up = UpAxis::PosZ;        ///< the world axis that points up: views and "height" follow it
  int width = 1200, height = 900;  ///< pixels, 16..8192
  View view = View::Perspective;
  std::vector<Layer> layers;  ///< drawn together (depth-tested), at least one point in all
  const Trajectory* trajectory = nullptr;  ///< drawn over the points as a 2-pixel polyline
  Rgb trajectory_color{20, 20, 20};
  bool color_bar = true;    ///< when a layer is coloured by height or by an attribute
  bool scale_bar = true;    ///< orthographic views only
  std::string bar_label;    ///< the colour bar's title ("" : "height" or the attribute's name)
  std::string units = "m";  ///< the scale bar's unit label (the cloud's units)
  /// The colour bar's values' unit, shown after its title ("" : `units` when coloured by
  /// height, none for an attribute).
  std::string bar_units;
  Rgb background{255, 255, 255};
  Parallel parallel;
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  ///< row-major, top row first, 3 bytes per pixel
  Rgb at(int x, int y) const;
};

struct RenderResult {
  Image image;
  double value_min = 0, value_max = 0;  ///< the colour map's range (when one was used)
  double units_per_pixel = 0;           ///< orthographic views
  std::size_t points_drawn = 0;         ///< splats that won at least one pixel
  /// The camera: world point -> pixel (x right, y down), empty when behind the camera.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< world -> camera
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();        ///< camera centre (perspective)
  double focal = 0, cx = 0, cy = 0;
  bool orthographic = true;
  std::optional<Eigen::Vector2d> pixel_of(const Eigen::Vector3d& world) const;
};

/// Throws ParameterError for bad parameters (no layer, a size out of range), InputError for an
/// attribute a layer's cloud does not have or when the layers hold no point.
RenderResult render(const RenderParams& params);

/// A colour by name (grey, red, green, blue, black, orange, purple) or as #rrggbb; ParameterError
/// otherwise.
Rgb parse_color(const std::string& s);

/// The colour map (a perceptually ordered blue-green-yellow ramp like viridis) at t in [0, 1].
Rgb color_map(double t);

/// The image as PNG bytes (stb_image_write); ParameterError when its size does not match its
/// pixels.
std::string encode_png(const Image& image);
/// Writes the image as PNG (encode_png), atomically, never over one of `inputs`.
void write_png(const std::filesystem::path& path, const Image& image,
               const std::vector<std::filesystem::path>& inputs = {});

}  // namespace slampost::render
