#pragma once
// The robot's lengths, its up axis and the OctoMap resolution, from the configuration and what
// the map shows (PLANNING.md, "Defaults from the map").
#include <string>
#include <vector>

#include "slampost/pipeline/pipeline.hpp"

namespace slampost::pipeline {

/// Metric defaults (RobotSetup::metric_defaults) by kind and scene.
inline constexpr double kRoadSpeed = 2.0;  ///< m/s: a ground path faster than a walk: a vehicle
inline constexpr double kRoadRadius = 0.9, kIndoorRadius = 0.3, kAerialRadius = 0.3;
inline constexpr double kRoadStep = 0.6, kIndoorStep = 0.25;
/// A ground robot's height when not given: this times the camera height.
inline constexpr double kHeightOverCamera = 1.125;
/// The most ESDF cells process computes (EsdfParams::max_cells).
inline constexpr std::size_t kEsdfMaxCells = 50'000'000;

/// Resolves cfg's robot and octree resolution against `base` (the raw map's spacing) and the
/// flown `path`, measuring what is not given: up (estimate_up, the image-down axes of `cameras`:
/// the keyframes, aligned; the path's when there are none), a ground robot's camera height
/// (estimate_camera_height over `raw`), the scene. Throws ParameterError naming the flag to
/// set and a value that would work.
RobotSetup setup_robot(const Config& cfg, const PointCloud& raw, const Trajectory& path,
                       const Trajectory& cameras, bool metric, LengthBase& base, RobotContext& out);

/// The final octree's ESDF into r.esdf and, for each found plan of each map, its smallest
/// distance in that map's ESDF (the raw one is computed for it and dropped). A field above
/// EsdfParams::max_cells is a warning, and no field.
void esdf_phase(const octo::OccupancyMap* raw, const octo::OccupancyMap* final_map, Result& r);

}  // namespace slampost::pipeline
