// The names of the MLS methods and projections, PCL's parameter defaults, and the JSON of a run.
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::upsample {

std::string_view to_string(Projection p) {
  switch (p) {
    case Projection::None:
      return "none";
    case Projection::Simple:
      return "simple";
    case Projection::Orthogonal:
      return "orthogonal";
  }
  return "?";
}

std::string_view to_string(Method m) {
  switch (m) {
    case Method::None:
      return "none";
    case Method::SampleLocalPlane:
      return "sample-local-plane";
    case Method::RandomUniformDensity:
      return "random-uniform-density";
    case Method::VoxelGridDilation:
      return "voxel-grid-dilation";
  }
  return "?";
}

Projection projection_from_string(std::string_view s) {
  for (auto p : {Projection::None, Projection::Simple, Projection::Orthogonal})
    if (s == to_string(p)) return p;
  throw ParameterError("unknown projection '" + std::string(s) +
                       "' (allowed: none, simple, orthogonal)");
}

Method method_from_string(std::string_view s) {
  for (auto m : {Method::None, Method::SampleLocalPlane, Method::RandomUniformDensity,
                 Method::VoxelGridDilation})
    if (s == to_string(m)) return m;
  throw ParameterError(
      "unknown upsampling method '" + std::string(s) +
      "' (allowed: none, sample-local-plane, random-uniform-density, voxel-grid-dilation)");
}

MlsParams pcl_compatible(MlsParams p) {
  p.bounds_margin = std::numeric_limits<double>::infinity();
  p.max_height = std::numeric_limits<double>::infinity();
  p.unfitted = Unfitted::Drop;
  p.radius_rule = RadiusRule::PclFloat;
  return p;
}

void to_json(nlohmann::ordered_json& j, const MlsResult& r) {
  using json = nlohmann::ordered_json;
  j = json::object();
  j["input_points"] = r.input_points;
  j["output_points"] = r.cloud.size();
  j["unfitted_points"] = r.unfitted + r.degenerate;
  j["fits"] = {{"fitted", r.fitted},
               {"polynomial", r.polynomial_fits},
               {"unfitted", r.unfitted},
               {"degenerate", r.degenerate},
               {"failed_polynomials", r.failed_polynomials},
               {"kept_unfitted", r.kept_unfitted}};
  json g;
  g["capped"] = r.capped;
  g["bounds_margin"] = std::isfinite(r.bounds_margin) ? json(r.bounds_margin) : json("off");
  g["dropped_outside_bounds"] = r.dropped_outside_bounds;
  g["max_height"] = std::isfinite(r.max_height) ? json(r.max_height) : json("off");
  g["height_limited"] = r.height_limited;
  if (r.voxels > 0) g["voxels"] = r.voxels, g["iterations_done"] = r.dilation_iterations_done;
  j["guard_rails"] = g;
  j["seconds"] = {
      {"fit", r.seconds.fit}, {"upsample", r.seconds.upsample}, {"total", r.seconds.total}};
}

}  // namespace slampost::upsample
