// Start/goal pairs on the flown path, the planning box, and the check of plans against the truth.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "slampost/core/error.hpp"
#include "slampost/core/random.hpp"
#include "slampost/planning/planner.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::planning {

std::vector<PlanPair> choose_pairs(const Trajectory& path, const PairParams& p,
                                   const PairPreference& prefer) {
  if (!(p.min_share >= 0.0 && p.min_share < 1.0))
    throw ParameterError("planner min_separation must be in [0, 1) (a share of the path's length)");
  const std::size_t n = path.size();
  std::vector<double> s(n, 0.0);  // arc length along the path
  for (std::size_t i = 1; i < n; ++i)
    s[i] = s[i - 1] + (path.positions[i] - path.positions[i - 1]).norm();
  std::vector<PlanPair> out;
  if (n < 2 || !(s.back() > 0)) return out;
  const double min_len = p.min_share * s.back();
  std::vector<std::size_t> goals;
  for (std::size_t k = 0; k < p.pairs; ++k) {
    Rng rng(mix64(p.seed + (k + 1) * Rng::kGolden));
    auto pick = [&rng](std::size_t m) {
      return std::min(m - 1, static_cast<std::size_t>(rng.uniform() * static_cast<double>(m)));
    };
    std::optional<PlanPair> first;
    for (int draw = 0; draw < 64; ++draw) {
      const std::size_t a = pick(n);
      goals.clear();
      for (std::size_t b = 0; b < n; ++b)
        if (b != a && std::abs(s[b] - s[a]) >= min_len) goals.push_back(b);
      if (goals.empty()) continue;
      const std::size_t b = goals[pick(goals.size())];
      const PlanPair c{a, b, std::abs(s[b] - s[a])};
      if (!first) first = c;
      if (!prefer || prefer(a, b)) {
        first = c;
        break;
      }
    }
    if (first) out.push_back(*first);
  }
  return out;
}

void planning_box(const Trajectory& path, double share, double pad, Eigen::Vector3d& lo,
                  Eigen::Vector3d& hi) {
  if (path.empty()) throw ParameterError("planning_box: the path is empty");
  if (!(share >= 0) || !(pad >= 0) || !std::isfinite(share) || !std::isfinite(pad))
    throw ParameterError("planning box margins must be finite and >= 0");
  lo = hi = path.positions[0];
  for (const auto& q : path.positions) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  const Eigen::Vector3d grow = (hi - lo) * share + Eigen::Vector3d::Constant(pad);
  lo -= grow;
  hi += grow;
}

struct Truth::Impl {
  std::vector<Eigen::Vector3f> points;  ///< ground robots: the band's points, height set to 0
  search::KdTree tree;
  bool ground = false;
  int k = 2;  ///< the up axis index (ground)
  explicit Impl(std::vector<Eigen::Vector3f> p, bool g, int up)
      : points(std::move(p)), tree(std::span<const Eigen::Vector3f>(points)), ground(g), k(up) {}
};

Truth::Truth(const std::vector<Eigen::Vector3f>& reference, const RobotModel& robot,
             double ground) {
  validate(robot);
  std::vector<Eigen::Vector3f> pts;
  const bool g = robot.type == RobotType::Ground;
  const int k = up_index(robot.up);
  if (!g) {
    pts = reference;
  } else {
    // The body's band, (ground + step, ground + height], as the grid's (cube_touches_body).
    for (const auto& q : reference) {
      const double h = height_of(q.cast<double>(), robot.up);
      if (h > ground + robot.step && h <= ground + robot.height) {
        Eigen::Vector3f f = q;
        f[k] = 0.0f;
        pts.push_back(f);
      }
    }
  }
  impl_ = std::make_unique<Impl>(std::move(pts), g, k);
}

Truth::~Truth() = default;
Truth::Truth(Truth&&) noexcept = default;
Truth& Truth::operator=(Truth&&) noexcept = default;

double Truth::clearance(const Eigen::Vector3d& p) const {
  Eigen::Vector3f q = p.cast<float>();
  if (impl_->ground) q[impl_->k] = 0.0f;
  std::uint32_t i = 0;
  double d2 = 0;
  if (!impl_->tree.nearest(q, &i, &d2)) return std::numeric_limits<double>::infinity();
  return std::sqrt(d2);
}

namespace {
void check_step(double step) {
  if (!(step > 0) || !std::isfinite(step))
    throw ParameterError("truth check: the sampling step must be a finite length > 0");
}
/// The smallest clearance on the segment a -> b, sampled every `step`, b excluded.
double segment_clearance(const Truth& t, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         double step) {
  const Eigen::Vector3d d = b - a;
  const auto m = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(d.norm() / step)));
  double c = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < m; ++s)
    c = std::min(c, t.clearance(a + d * (static_cast<double>(s) / static_cast<double>(m))));
  return c;
}
}  // namespace

double Truth::clearance(const std::vector<Eigen::Vector3d>& w, double step) const {
  check_step(step);
  double c = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < w.size(); ++i)
    c = std::min(c, segment_clearance(*this, w[i], w[i + 1], step));
  if (!w.empty()) c = std::min(c, clearance(w.back()));
  return c;
}

double Truth::path_clearance(const Trajectory& path, double max_gap, double step) const {
  check_step(step);
  double c = std::numeric_limits<double>::infinity();
  for_each_path_sample(path, max_gap, step,
                       [&](const Eigen::Vector3d& p) { c = std::min(c, clearance(p)); });
  return c;
}

void check_against_truth(PlanReport& report, const Truth& truth, double radius, double step,
                         const Parallel& parallel) {
  check_step(step);
  if (!(radius >= 0)) throw ParameterError("truth check: the radius must be >= 0");
  parallel.for_range(report.plans.size(), 1, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      Plan& p = report.plans[k];
      if (!p.found) continue;
      p.truth_clearance = truth.clearance(p.waypoints, step);
      p.collides_truth = p.truth_clearance < radius ? 1 : 0;
    }
  });
  report.colliding = 0;
  report.closest_to_truth = -1.0;
  for (const Plan& p : report.plans) {
    report.colliding += p.collides_truth == 1;
    if (p.found && (report.closest_to_truth < 0 || p.truth_clearance < report.closest_to_truth))
      report.closest_to_truth = p.truth_clearance;
  }
}

}  // namespace slampost::planning
