// The radius outlier filter (filters/outlier.hpp, PCL's RadiusOutlierRemoval): the whole
// definition of the stage.
#include "slampost/filters/outlier.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  filters::RadiusParams p;
  p.radius = resolved(s, "radius", base);
  p.min_neighbors = s.integer("min_neighbors");
  p.duplicates = duplicates_of(s);
  p.negative = s.flag("negative");
  p.parallel = ctx.parallel;
  r.filter = filters::radius_outlier_removal(cloud, p);
  r.parameters = {{"radius", p.radius}, {"min_neighbors", p.min_neighbors}};
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "radius outlier removal (PCL semantics): keep points with at least min_neighbors "
    "other points within radius";

StageType radius() {
  StageType t = stage_type_of("radius", StageRole::Filter, kSummary,
                              {length("radius", {3.0, true}, true, "search radius"),
                               integer("min_neighbors", filters::RadiusParams{}.min_neighbors, 0,
                                       1000000, "other points required within radius"),
                               duplicates(), flag("negative", false, "keep the outliers instead")},
                              false);
  t.run = run;
  t.label_params = {"radius", "min_neighbors"};
  t.short_names = {{"radius", "r"}, {"min_neighbors", "b"}};
  t.shared_pass = [](const Stage& s) { return pcl_shared_pass(s, SharedPass::Radius); };
  t.example = "map.ply clean.ply --radius 3x --min-neighbors 4";
  return t;
}

}  // namespace slampost::pipeline::stages
