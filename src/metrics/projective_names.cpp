// The names of the projective pixel-match rules and the JSON of a projective result
// (metrics/projective.hpp).
#include <nlohmann/json.hpp>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/metrics/projective.hpp"

namespace slampost::metrics {

void to_json(nlohmann::ordered_json& j, const ProjectiveResult& r) {
  j = nlohmann::ordered_json::object();
  j["match"] = to_string(r.match);
  j["keyframes"] = r.keyframes;
  j["map_points"] = r.map_points;
  j["correspondences"] = r.correspondences;
  j["matched_map_points"] = r.matched_map_points;
  j["matched_share"] = r.matched_share;
  j["reference_diagonal"] = r.reference_diagonal;
  j["mean_abs"] = r.mean_abs;
  j["median_abs"] = r.median_abs;
  j["rmse"] = r.rmse;
  j["deviation_pct"] = r.deviation_pct;
  j["seconds"] = r.seconds;
}

PixelMatch pixel_match_from_string(const std::string& s) {
  if (s == "nearest") return PixelMatch::Nearest;
  if (s == "every") return PixelMatch::Every;
  throw ParameterError("pixel match '" + s + "' is not one of: nearest, every");
}

const char* to_string(PixelMatch m) {
  return m == PixelMatch::Every ? "every" : "nearest";
}

}  // namespace slampost::metrics
