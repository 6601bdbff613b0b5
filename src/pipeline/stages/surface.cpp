// The surface upsampler (upsample/surface.hpp, Open3D's screened Poisson in a plugin): the
// whole definition of the stage.
#include <algorithm>
#include <cmath>

#include "slampost/search/kdtree.hpp"
#include "slampost/upsample/surface.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

/// The camera each point was seen from: its first_keyframe, else the nearest keyframe position.
std::vector<Eigen::Vector3d> viewpoints_of(const PointCloud& cloud, const Trajectory& kf,
                                           const Parallel& par) {
  std::vector<Eigen::Vector3d> v(cloud.size());
  const Attribute* a = cloud.find_attribute("first_keyframe");
  std::vector<Eigen::Vector3f> cams;
  for (const auto& c : kf.positions) cams.push_back(c.cast<float>());
  const search::KdTree tree(cams);
  par.for_range(cloud.size(), 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const double k = a ? a->values[i] : -1.0;
      if (k >= 0 && k < static_cast<double>(kf.size()) && k == std::floor(k)) {
        v[i] = kf.positions[static_cast<std::size_t>(k)];
      } else {
        std::uint32_t j = 0;
        double d2 = 0;
        tree.nearest(cloud.positions[i], &j, &d2);
        v[i] = kf.positions[j];
      }
    }
  });
  return v;
}

/// Normals toward the keyframes when there are.
void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  r.name = "upsample:surface";
  upsample::SurfaceParams p;
  p.depth = s.integer("depth");
  p.scale = s.number("scale");
  p.normal_neighbors = s.integer("normal_neighbors");
  p.density_quantile = s.number("density_quantile");
  p.max_distance = resolved(s, "max_distance", base);
  p.spacing = std::max(resolved(s, "spacing", base), ctx.target_spacing);
  p.max_output_points = static_cast<std::size_t>(s.number("max_points"));
  p.parallel = ctx.parallel;
  std::vector<Eigen::Vector3d> views;
  if (ctx.keyframes && !ctx.keyframes->empty())
    views = viewpoints_of(cloud, *ctx.keyframes, ctx.parallel);
  p.viewpoints = views;
  upsample::SurfaceResult sr = upsample::surface(cloud, p);
  r.mls.cloud = std::move(sr.cloud);
  r.mls.input_points = cloud.size();
  r.parameters = {{"depth", p.depth},
                  {"max_distance", p.max_distance},
                  {"spacing", p.spacing},
                  {"density_quantile", p.density_quantile},
                  {"oriented_by_keyframes", views.empty() ? 0.0 : 1.0}};
  r.statistics = {{"mesh_vertices", static_cast<double>(sr.mesh_vertices)},
                  {"mesh_triangles", static_cast<double>(sr.mesh_triangles)},
                  {"trimmed_by_density", static_cast<double>(sr.trimmed_by_density)},
                  {"trimmed_by_distance", static_cast<double>(sr.trimmed_by_distance)},
                  {"kept_triangles", static_cast<double>(sr.kept_triangles)}};
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "screened Poisson surface (Open3D) with normals toward the observing keyframes, "
    "trimmed by density and distance to the input, sampled uniformly";

StageType surface() {
  std::vector<ParamSpec> params{
      integer("depth", 9, 1, 16, "Poisson octree depth"),
      number("scale", 1.1, 1, 100, "reconstruction box / the input's bounding box"),
      integer("normal_neighbors", 20, 3, 1000, "points per normal fit"),
      number("density_quantile", 0.05, 0, 0.99, "trim vertices below this density quantile"),
      length("max_distance", {2.0, true}, true, "trim vertices farther from every input point"),
      length("spacing", {0.5, true}, true, "spacing of the output samples"),
      number("max_points", 20'000'000, 1, 1e9, "at most this many samples (the spacing grows)")};
  const std::vector<ParamSpec> fs = free_space_params();
  params.insert(params.end(), fs.begin(), fs.end());
  StageType t = stage_type_of("surface", StageRole::Upsampler, kSummary, params, false);
  t.run = run;
  t.example = "map.ply mesh-samples.ply --method surface --keyframes keyframes.txt --spacing 0.5x";
  return t;
}

}  // namespace slampost::pipeline::stages
