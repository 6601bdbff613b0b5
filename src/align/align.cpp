#include "slampost/align/align.hpp"

#include <nlohmann/json.hpp>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "slampost/core/error.hpp"

namespace slampost::align {

std::string_view to_string(Method m) {
  switch (m) {
    case Method::Sim3:
      return "sim3";
    case Method::SE3:
      return "se3";
    case Method::PerAxis:
      return "per-axis";
    case Method::Origin:
      return "origin";
    case Method::None:
      return "none";
  }
  return "?";
}

Method method_from_string(std::string_view s) {
  if (s == "sim3") return Method::Sim3;
  if (s == "se3") return Method::SE3;
  if (s == "per-axis") return Method::PerAxis;
  if (s == "origin") return Method::Origin;
  if (s == "none") return Method::None;
  throw ParameterError("unknown alignment method '" + std::string(s) +
                       "', expected sim3, se3, per-axis, origin or none");
}

namespace {
Eigen::Vector3d centroid(const std::vector<Eigen::Vector3d>& v) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& p : v) m += p;
  return m / static_cast<double>(v.size());
}
/// Share of `stamps` (times `scale`, plus `offset`) within [lo - slack, hi + slack].
double share_within(const std::vector<double>& stamps, double scale, double offset, double lo,
                    double hi, double slack) {
  std::size_t in = 0;
  for (const double s : stamps) {
    const double t = s * scale + offset;
    in += t >= lo - slack && t <= hi + slack;
  }
  return static_cast<double>(in) / static_cast<double>(stamps.size());
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

/// "first .. last (span S)" of a trajectory's stamps.
std::string time_range(const Trajectory& t) {
  const auto [lo, hi] = std::minmax_element(t.stamps.begin(), t.stamps.end());
  return num(*lo) + " .. " + num(*hi) + " (span " + num(*hi - *lo) + ")";
}

}  // namespace

InputError few_pairs_error(const Trajectory& ref, const Trajectory& est, const AssociationParams& p,
                           std::size_t pairs, std::size_t of) {
  // Every stamp associated: the trajectories are too short, the offset is not to blame.
  if (pairs == of && of < 3)
    return InputError("alignment needs at least 3 pose pairs: the estimate has " +
                      std::to_string(est.size()) + " poses, the reference " +
                      std::to_string(ref.size()) + ", and all " + std::to_string(pairs) +
                      " possible pairs associate");
  return InputError("only " + std::to_string(pairs) + " of " + std::to_string(of) +
                    " stamps associate within t_max_diff " + num(p.t_max_diff) + " s (t_offset " +
                    num(p.t_offset) + " s): the reference's stamps run " + time_range(ref) +
                    ", the estimate's " + time_range(est) +
                    ". If the two count from different epochs, set the offset (--t-offset); if one "
                    "counts nanoseconds and the other seconds, convert one (stamps above 1e14 are "
                    "read as nanoseconds); a coarse rate may need a larger --t-max-diff");
}

double stamp_unit_factor(const Trajectory& ref, const Trajectory& est, const AssociationParams& p) {
  if (!ref.has_stamps() || !est.has_stamps() || ref.size() < 2 || est.size() < 2) return 1.0;
  const auto [rlo, rhi] = std::minmax_element(ref.stamps.begin(), ref.stamps.end());
  const auto [elo, ehi] = std::minmax_element(est.stamps.begin(), est.stamps.end());
  const double ratio = (*ehi - *elo) / (*rhi - *rlo);
  if (!(ratio > 0) || !std::isfinite(ratio)) return 1.0;
  // Spans a billion apart (within a factor of 100 either way: a trajectory may cover a part of
  // the other) and time ranges that overlap only once one is read in the other unit.
  const double f = ratio > 1e7 && ratio < 1e11 ? 1e-9 : ratio > 1e-11 && ratio < 1e-7 ? 1e9 : 1.0;
  if (f == 1.0) return 1.0;
  return share_within(est.stamps, f, p.t_offset, *rlo, *rhi, p.t_max_diff) >= 0.9 ? f : 1.0;
}

namespace {
/// A stamp of the shorter trajectory given twice (a duplicated pose) pairs once: the pairs
/// would count it twice and weigh it twice in the fit. Keeps the first of each stamp (in the
/// pairs' order); returns how many were dropped.
std::size_t pair_each_stamp_once(const std::vector<double>& s_short, std::vector<std::uint32_t>& is,
                                 std::vector<std::uint32_t>& il) {
  std::vector<std::uint32_t> order(is.size());
  for (std::uint32_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t x, std::uint32_t y) {
    return s_short[is[x]] < s_short[is[y]];
  });
  std::vector<char> keep(is.size(), 1);
  std::size_t repeated = 0;
  for (std::size_t k = 1; k < order.size(); ++k)
    if (s_short[is[order[k]]] == s_short[is[order[k - 1]]]) keep[order[k]] = 0, ++repeated;
  std::size_t w = 0;
  for (std::size_t k = 0; k < is.size(); ++k)
    if (keep[k]) is[w] = is[k], il[w] = il[k], ++w;
  is.resize(w);
  il.resize(w);
  return repeated;
}
}  // namespace

Association associate(const Trajectory& ref, const Trajectory& est, const AssociationParams& p) {
  if (!std::isfinite(p.t_max_diff) || p.t_max_diff < 0)
    throw ParameterError("t_max_diff must be a finite number >= 0");
  if (!std::isfinite(p.t_offset)) throw ParameterError("t_offset must be finite");
  Association a;
  if (!ref.has_stamps() || !est.has_stamps()) {
    if (ref.size() != est.size())
      throw InputError("index association (no timestamps): the trajectories have " +
                       std::to_string(ref.size()) + " and " + std::to_string(est.size()) +
                       " poses, expected equal lengths");
    a.by_index = true;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      a.ref.push_back(static_cast<std::uint32_t>(i));
      a.est.push_back(static_cast<std::uint32_t>(i));
    }
    return a;
  }
  a.est_stamp_scale = stamp_unit_factor(ref, est, p);
  std::vector<double> est_stamps = est.stamps;
  if (a.est_stamp_scale != 1.0) {
    for (auto& s : est_stamps) s *= a.est_stamp_scale;
    a.note = a.est_stamp_scale < 1
                 ? "the estimate's stamps read as nanoseconds (its time range matches the "
                   "reference's only so): converted to seconds"
                 : "the reference's stamps read as nanoseconds (the estimate's time range matches "
                   "it only so): the estimate's seconds converted to nanoseconds";
  }
  // evo: the second trajectory (the estimate) is offset; the shorter one drives the search.
  const bool est_longer = est.size() > ref.size();
  const std::vector<double>& s_short = est_longer ? ref.stamps : est_stamps;
  std::vector<double> s_long = est_longer ? est_stamps : ref.stamps;
  const double off = est_longer ? p.t_offset : -p.t_offset;
  for (auto& s : s_long) s += off;
  const bool sorted = std::is_sorted(s_long.begin(), s_long.end());
  std::vector<std::uint32_t> is, il;
  for (std::size_t i = 0; i < s_short.size(); ++i) {
    const double t = s_short[i];
    std::size_t best = 0;
    if (sorted) {
      const auto it = std::lower_bound(s_long.begin(), s_long.end(), t);
      const std::size_t hi = static_cast<std::size_t>(it - s_long.begin());
      // Candidates hi-1 and hi, plus equal stamps before hi-1 so that the first minimum wins.
      std::size_t lo = hi > 0 ? hi - 1 : 0;
      while (lo > 0 && s_long[lo - 1] == s_long[lo]) --lo;
      best = lo;
      double bd = std::abs(s_long[lo] - t);
      for (std::size_t j = lo + 1; j <= std::min(hi, s_long.size() - 1); ++j) {
        const double d = std::abs(s_long[j] - t);
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
    } else {
      double bd = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < s_long.size(); ++j) {
        const double d = std::abs(s_long[j] - t);
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
    }
    if (std::abs(s_long[best] - t) <= p.t_max_diff) {
      is.push_back(static_cast<std::uint32_t>(i));
      il.push_back(static_cast<std::uint32_t>(best));
    }
  }
  const std::size_t repeated = pair_each_stamp_once(s_short, is, il);
  if (repeated) {
    a.note += std::string(a.note.empty() ? "" : "; ") + std::to_string(repeated) + " poses of " +
              (est_longer ? "the reference" : "the estimate") +
              " repeat the stamp of another pose: each stamp pairs once";
    a.repeated_stamps = repeated;
  }
  if (is.empty()) throw few_pairs_error(ref, est, p, 0, s_short.size());
  a.ref = est_longer ? is : il;
  a.est = est_longer ? il : is;
  return a;
}

Alignment umeyama(const std::vector<Eigen::Vector3d>& x, const std::vector<Eigen::Vector3d>& y,
                  bool with_scale) {
  if (x.size() != y.size()) throw ParameterError("umeyama: point sets differ in size");
  const std::size_t n = x.size();
  if (n < 3)
    throw InputError("alignment needs at least 3 associated pose pairs, got " + std::to_string(n));
  const Eigen::Vector3d mx = centroid(x), my = centroid(y);
  double sigma = 0;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    sigma += (x[i] - mx).squaredNorm();
    cov += (y[i] - my) * (x[i] - mx).transpose();
  }
  sigma /= static_cast<double>(n);
  cov /= static_cast<double>(n);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  const double eps = std::numeric_limits<double>::epsilon();
  const int rank = (d.array() > eps).count();
  if (rank < 2 || d(1) <= 1e-12 * d(0))
    throw InputError("degenerate trajectory configuration (singular values " +
                     std::to_string(d(0)) + ", " + std::to_string(d(1)) + ", " +
                     std::to_string(d(2)) +
                     "): the motion is (nearly) collinear or static, alignment is not possible");
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  Alignment a;
  a.method = with_scale ? Method::Sim3 : Method::SE3;
  a.rotation = svd.matrixU() * S * svd.matrixV().transpose();
  a.scale = with_scale ? (d.asDiagonal() * S).trace() / sigma : 1.0;
  if (!std::isfinite(a.scale) || a.scale <= 0)
    throw InputError("alignment produced a non-positive scale: degenerate estimate");
  a.translation = my - a.scale * (a.rotation * mx);
  return a;
}

ApeStats ape_translation(const Trajectory& ref, const Trajectory& est, const Association& as,
                         const Alignment& al) {
  ApeStats s;
  s.pairs = as.size();
  s.errors.resize(s.pairs);
  for (std::size_t i = 0; i < s.pairs; ++i)
    s.errors[i] = (ref.positions[as.ref[i]] - al.apply(est.positions[as.est[i]])).norm();
  if (s.pairs == 0) return s;
  double sum = 0, sq = 0;
  for (double e : s.errors) {
    sum += e;
    sq += e * e;
  }
  const double n = static_cast<double>(s.pairs);
  s.mean = sum / n;
  s.rmse = std::sqrt(sq / n);
  double var = 0;
  for (double e : s.errors) var += (e - s.mean) * (e - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> sorted = s.errors;
  std::sort(sorted.begin(), sorted.end());
  s.min = sorted.front();
  s.max = sorted.back();
  s.median =
      s.pairs % 2 ? sorted[s.pairs / 2] : 0.5 * (sorted[s.pairs / 2 - 1] + sorted[s.pairs / 2]);
  return s;
}

AlignResult align_trajectories(const Trajectory& ref, const Trajectory& est, const AlignParams& p) {
  ref.validate();
  est.validate();
  if (ref.empty() || est.empty())
    throw InputError(std::string("alignment: the ") + (ref.empty() ? "reference" : "estimate") +
                     " has no poses");
  AlignResult r;
  r.association = associate(ref, est, p.association);
  if (r.association.size() < 3 && !r.association.by_index && p.method != Method::Origin &&
      p.method != Method::None)
    throw few_pairs_error(ref, est, p.association, r.association.size(),
                          std::min(ref.size(), est.size()));
  const std::size_t n =
      p.n_to_align == 0 ? r.association.size() : std::min(p.n_to_align, r.association.size());
  std::vector<Eigen::Vector3d> x(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = est.positions[r.association.est[i]];
    y[i] = ref.positions[r.association.ref[i]];
  }
  switch (p.method) {
    case Method::Sim3:
      r.alignment = umeyama(x, y, true);
      break;
    case Method::SE3:
      r.alignment = umeyama(x, y, false);
      break;
    case Method::PerAxis: {
      const Alignment sim = umeyama(x, y, true);
      // Per reference axis a: y_a - mean_y_a = s_a * (R (x - mean_x))_a, least squares.
      const Eigen::Vector3d mx = centroid(x), my = centroid(y);
      Eigen::Vector3d num = Eigen::Vector3d::Zero(), den = Eigen::Vector3d::Zero();
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d u = sim.rotation * (x[i] - mx), v = y[i] - my;
        num += u.cwiseProduct(v);
        den += u.cwiseProduct(u);
      }
      Alignment a;
      a.method = Method::PerAxis;
      a.rotation = sim.rotation;
      for (int k = 0; k < 3; ++k) {
        // An axis without motion cannot be scaled on its own: use the Sim(3) scale there.
        a.axis_scale[k] =
            den[k] > 1e-12 * den.sum() && num[k] / den[k] > 0 ? num[k] / den[k] : sim.scale;
      }
      a.scale = 1.0;
      a.translation = my - a.axis_scale.cwiseProduct(a.rotation * mx);
      r.alignment = a;
      break;
    }
    case Method::Origin: {
      const std::uint32_t ir = r.association.ref[0], ie = r.association.est[0];
      Alignment a;
      a.method = Method::Origin;
      a.rotation = (ref.orientations[ir] * est.orientations[ie].inverse()).toRotationMatrix();
      a.translation = ref.positions[ir] - a.rotation * est.positions[ie];
      r.alignment = a;
      break;
    }
    case Method::None:
      r.alignment = Alignment{};
      break;
  }
  r.ape = ape_translation(ref, est, r.association, r.alignment);
  return r;
}

PointCloud apply(const Alignment& al, const PointCloud& cloud) {
  PointCloud out = cloud;
  for (auto& p : out.positions) p = al.apply(p.cast<double>()).cast<float>();
  if (out.has_normals()) {
    const Eigen::Matrix3d L = al.axis_scale.asDiagonal() * al.rotation;
    const Eigen::Matrix3d N = L.inverse().transpose();
    for (auto& nrm : out.normals) {
      const Eigen::Vector3d v = N * nrm.cast<double>();
      const double len = v.norm();
      nrm = (len > 0 ? v / len : v).cast<float>();
    }
  }
  return out;
}

Trajectory apply(const Alignment& al, const Trajectory& traj) {
  Trajectory out = traj;
  const Eigen::Quaterniond q(al.rotation);
  for (std::size_t i = 0; i < out.size(); ++i) {
    out.positions[i] = al.apply(traj.positions[i]);
    out.orientations[i] = (q * traj.orientations[i]).normalized();
  }
  return out;
}

void to_json(nlohmann::ordered_json& j, const AlignResult& r) {
  const Alignment& al = r.alignment;
  j = nlohmann::ordered_json::object();
  j["method"] = std::string(to_string(al.method));
  j["association"] = r.association.by_index ? "index" : "timestamps";
  if (r.association.est_stamp_scale != 1.0) {
    j["est_stamp_scale"] = r.association.est_stamp_scale;
    j["stamp_note"] = r.association.note;
  }
  j["pairs"] = r.ape.pairs;
  j["rmse"] = r.ape.rmse;
  j["mean"] = r.ape.mean;
  j["median"] = r.ape.median;
  j["std"] = r.ape.std;
  j["min"] = r.ape.min;
  j["max"] = r.ape.max;
  j["scale"] = al.scale;
  if (al.method == Method::PerAxis)
    j["axis_scale"] = {al.axis_scale.x(), al.axis_scale.y(), al.axis_scale.z()};
  nlohmann::ordered_json R = nlohmann::ordered_json::array();
  for (int i = 0; i < 3; ++i)
    R.push_back({al.rotation(i, 0), al.rotation(i, 1), al.rotation(i, 2)});
  j["rotation"] = R;
  j["translation"] = {al.translation.x(), al.translation.y(), al.translation.z()};
}

}  // namespace slampost::align
