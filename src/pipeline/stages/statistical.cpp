// The statistical outlier filter (filters/outlier.hpp, PCL's StatisticalOutlierRemoval): the
// whole definition of the stage.
#include "slampost/filters/outlier.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase&,
         StageResult& r) {
  filters::StatisticalParams p;
  p.k = s.integer("k");
  p.std_mul = s.number("std");
  p.duplicates = duplicates_of(s);
  p.negative = s.flag("negative");
  p.parallel = ctx.parallel;
  auto res = filters::statistical_outlier_removal(cloud, p);
  r.parameters = {{"k", p.k}, {"std", p.std_mul}, {"threshold", res.threshold}};
  r.statistics = {{"mean", res.mean}, {"std", res.stddev}, {"threshold", res.threshold}};
  r.filter = std::move(res);
  if (cloud.size() > 1 && static_cast<std::size_t>(p.k) >= cloud.size() - 1)
    r.warnings.push_back(
        format("stage 'statistical': k %d is at least the %zu other points: every point's "
               "mean distance is taken over all of them (PCL's semantics), so the filter only "
               "sees the cloud's spread",
               p.k, cloud.size() - 1));
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "statistical outlier removal (PCL semantics): drop points whose mean distance to "
    "their k nearest neighbours exceeds mean + std * sigma";

StageType statistical() {
  const filters::StatisticalParams d;
  StageType t =
      stage_type_of("statistical", StageRole::Filter, kSummary,
                    {integer("k", d.k, 1, 1000, "neighbours per point, the point itself excluded"),
                     number("std", d.std_mul, -1e6, 1e6, "std-dev multiplier h"), duplicates(),
                     flag("negative", false, "keep the outliers instead")},
                    false);
  t.run = run;
  t.label_params = {"k", "std"};
  t.short_names = {{"std", "h"}};
  t.shared_pass = [](const Stage& s) { return pcl_shared_pass(s, SharedPass::Statistical); };
  t.example = "map.ply clean.ply --k 50 --std 1.0 --removed outliers.ply --json";
  return t;
}

}  // namespace slampost::pipeline::stages
