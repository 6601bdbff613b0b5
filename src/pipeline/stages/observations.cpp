// The observations filter (filters/vslam.hpp): the whole definition of the stage, and the
// example of docs/DESIGN.md, "Adding a stage".
#include "slampost/filters/vslam.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext&, LengthBase&,
         StageResult& r) {
  filters::ObservationParams p;
  if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
  p.min_observations = s.number("min");
  r.filter = filters::observation_filter(cloud, p);
  r.parameters = {{"min", p.min_observations}};
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "keep points observed at least min times (per-point observation attribute)";

StageType observations() {
  StageType t =
      stage_type_of("observations", StageRole::Filter, kSummary,
                    {number("min", filters::ObservationParams{}.min_observations, 0, 1e9,
                            "minimum observation count"),
                     text("attribute", "", "attribute holding the count (\"\": observations)")},
                    false);
  t.run = run;
  t.example = "map.ply clean.ply --min 3";
  return t;
}

}  // namespace slampost::pipeline::stages
