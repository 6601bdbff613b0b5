#include "slampost/io/trajectory_io.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::io {

using detail::quote;

std::string_view to_string(TrajectoryFormat f) {
  switch (f) {
    case TrajectoryFormat::Auto:
      return "auto";
    case TrajectoryFormat::Tum:
      return "tum";
    case TrajectoryFormat::Kitti:
      return "kitti";
    case TrajectoryFormat::Euroc:
      return "euroc";
  }
  return "?";
}

TrajectoryFormat trajectory_format_from_string(std::string_view s) {
  const std::string l = detail::lower(s);
  if (l == "auto") return TrajectoryFormat::Auto;
  if (l == "tum") return TrajectoryFormat::Tum;
  if (l == "kitti") return TrajectoryFormat::Kitti;
  if (l == "euroc") return TrajectoryFormat::Euroc;
  throw ParameterError("unknown trajectory format '" + std::string(s) +
                       "', expected auto, tum, kitti or euroc");
}

namespace {

bool is_comment(std::string_view l) {
  while (!l.empty() && detail::is_space(l.front())) l.remove_prefix(1);
  return l.empty() || l.front() == '#' || l.starts_with("//") || l.starts_with("%");
}

/// An integer stamp exactly: digits, or digits with a fraction of zeros only (ORB-SLAM3's EuRoC
/// ground truth writes "1403636580863555584.0000000000"): the integer part as an integer, which
/// a double would round to 256 ns.
bool parse_integral(std::string_view tok, std::int64_t& out) {
  if (const std::size_t dot = tok.find('.'); dot != std::string_view::npos) {
    const std::string_view frac = tok.substr(dot + 1);
    if (dot == 0 || frac.find_first_not_of('0') != std::string_view::npos) return false;
    tok = tok.substr(0, dot);
  }
  return detail::parse_int64(tok, out);
}

/// Splits a data line (at commas when it has any, else at spaces) into toks and their values v;
/// false when a token is not a number (or the line is empty).
bool numeric_row(std::string_view line, std::vector<std::string_view>& toks, std::vector<double>& v,
                 bool& commas) {
  commas = line.find(',') != std::string_view::npos;
  detail::split(line, toks, commas);
  v.resize(toks.size());
  bool numeric = !toks.empty();
  for (std::size_t i = 0; i < toks.size() && numeric; ++i)
    numeric = detail::parse_double(toks[i], v[i]);
  return numeric;
}

/// The format one data row fits with a valid rotation (Auto: none).
TrajectoryFormat row_format(const std::vector<std::string_view>& toks, const std::vector<double>& v,
                            bool commas) {
  auto unit = [](double w, double x, double y, double z) {
    return std::abs(std::sqrt(w * w + x * x + y * y + z * z) - 1.0) < 1e-3;
  };
  if (commas && toks.size() >= 8) {
    std::int64_t ns = 0;
    if (parse_integral(toks[0], ns) && unit(v[4], v[5], v[6], v[7])) return TrajectoryFormat::Euroc;
    return TrajectoryFormat::Auto;
  }
  if (toks.size() == 8 && unit(v[7], v[4], v[5], v[6])) return TrajectoryFormat::Tum;
  if (toks.size() == 12) {
    Eigen::Matrix3d R;
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    if (R.allFinite() &&
        (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-3 &&
        std::abs(R.determinant() - 1.0) < 1e-3)
      return TrajectoryFormat::Kitti;
  }
  return TrajectoryFormat::Auto;
}

std::vector<double> parse_times(std::string_view bytes, std::string_view source) {
  std::vector<double> t;
  detail::LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> toks;
  while (lines.next(line)) {
    if (is_comment(line)) continue;
    detail::split(line, toks, true);
    double v;
    if (toks.size() != 1 || !detail::parse_double(toks[0], v))
      throw_input_error({source, lines.line(), UINT64_MAX},
                        "expected one time in seconds per line");
    t.push_back(v);
  }
  return t;
}

/// The format of the first data row for TrajectoryFormat::Auto: EuRoC (commas, >= 8 columns,
/// nanosecond stamps), TUM (8 columns), KITTI (12); a note when commas with 8 columns read as TUM.
TrajectoryFormat detect_format(const std::vector<std::string_view>& toks,
                               const std::vector<double>& v, bool commas,
                               const SourceLocation& here, std::vector<std::string>& notes) {
  if (commas && toks.size() >= 8 && v[0] > 1e14) return TrajectoryFormat::Euroc;
  if (commas && toks.size() == 8) {
    notes.push_back(
        "comma-separated 8 columns with stamps in seconds: read as TUM (t tx ty tz qx qy qz "
        "qw); use --format euroc for scalar-first quaternions");
    return TrajectoryFormat::Tum;
  }
  if (toks.size() == 12) return TrajectoryFormat::Kitti;
  if (toks.size() == 8) return TrajectoryFormat::Tum;
  throw_input_error(here, "cannot tell the trajectory format from " + std::to_string(toks.size()) +
                              " columns: expected 8 (TUM), 12 (KITTI) or >= 8 "
                              "comma-separated with nanosecond stamps (EuRoC)");
}

/// One data row of `format` as a stamp (its unit as written), position and rotation; false
/// when a KITTI row's matrix is not finite (the row is dropped).
bool row_pose(TrajectoryFormat format, const std::vector<std::string_view>& toks,
              const std::vector<double>& v, bool commas, const SourceLocation& here, double& stamp,
              Eigen::Vector3d& p, Eigen::Quaterniond& q) {
  switch (format) {
    case TrajectoryFormat::Tum:
      if (toks.size() != 8)
        throw_input_error(here, "expected 8 values 't tx ty tz qx qy qz qw', found " +
                                    std::to_string(toks.size()));
      stamp = v[0];
      p = {v[1], v[2], v[3]};
      q = Eigen::Quaterniond(v[7], v[4], v[5], v[6]);
      break;
    case TrajectoryFormat::Euroc:
      if (toks.size() < 8)
        throw_input_error(here,
                          "expected at least 8 values 'ns, px, py, pz, qw, qx, qy, qz', found " +
                              std::to_string(toks.size()));
      if (std::int64_t ns = 0; !parse_integral(toks[0], ns))
        throw_input_error(
            here, "EuRoC stamps are integer nanoseconds, found " + quote(toks[0]) +
                      (commas ? "" : " in a space-separated row") +
                      (std::abs(v[0]) > 1e14
                           ? ": a fraction of a nanosecond (only a fraction of zeros is read)"
                           : ": is this a TUM file (stamps in seconds; --format tum)?"));
      stamp = v[0];
      p = {v[1], v[2], v[3]};
      q = Eigen::Quaterniond(v[4], v[5], v[6], v[7]);
      break;
    case TrajectoryFormat::Kitti: {
      if (toks.size() != 12)
        throw_input_error(
            here, "expected 12 values (3x4 row-major [R|t]), found " + std::to_string(toks.size()));
      Eigen::Matrix3d R;
      R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
      p = {v[3], v[7], v[11]};
      if (!R.allFinite() || !p.allFinite()) return false;
      const double det = R.determinant();
      if (!(std::abs(det - 1.0) < 1e-2))
        throw_input_error(here, "the 3x3 rotation block has determinant " + std::to_string(det) +
                                    ", expected a rotation (1)");
      q = Eigen::Quaterniond(R);
      break;
    }
    case TrajectoryFormat::Auto:
      break;
  }
  return true;
}

/// The stamps in seconds: EuRoC's nanoseconds (and TUM stamps that are all > 1e14) replaced by
/// their exact conversions `ns_seconds`; KITTI's from the times file, one a pose.
void finish_stamps(TrajectoryData& out, TrajectoryFormat format, std::uint64_t rows,
                   std::vector<double>& ns_seconds, std::string_view source,
                   std::string_view kitti_times, std::string_view times_source) {
  Trajectory& tr = out.trajectory;
  if (format == TrajectoryFormat::Euroc) {
    tr.stamps = ns_seconds;
    out.report.notes.push_back("EuRoC stamps converted from nanoseconds to seconds");
  } else if (format == TrajectoryFormat::Tum && !tr.stamps.empty()) {
    bool ns = true;
    for (double s : tr.stamps) ns = ns && s > 1e14;
    if (ns) {
      tr.stamps = ns_seconds;
      out.report.notes.push_back(
          "timestamps look like nanoseconds (all > 1e14): converted to seconds");
    }
  }
  if (format == TrajectoryFormat::Kitti && !kitti_times.empty()) {
    std::vector<double> t = parse_times(kitti_times, times_source);
    if (t.size() != rows)
      throw InputError(std::string(times_source) + ": " + std::to_string(t.size()) +
                       " times for the " + std::to_string(rows) + " poses of " +
                       std::string(source));
    if (out.report.dropped_non_finite > 0)
      throw InputError(std::string(source) +
                       ": non-finite poses cannot be matched with the times file");
    tr.stamps = std::move(t);
  }
}

}  // namespace

TrajectoryData parse_trajectory(std::string_view bytes, std::string_view source,
                                TrajectoryFormat format, std::string_view kitti_times,
                                std::string_view times_source) {
  TrajectoryData out;
  Trajectory& tr = out.trajectory;
  detail::LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> toks;
  std::vector<double> v;
  bool header_skipped = false;
  std::uint64_t rows = 0;
  std::vector<double> ns_seconds;
  while (lines.next(line)) {
    if (is_comment(line)) continue;
    const SourceLocation here{source, lines.line(), UINT64_MAX};
    bool commas = false;
    const bool numeric = numeric_row(line, toks, v, commas);
    if (!numeric) {
      if (rows == 0 && !header_skipped) {  // a header line such as "#timestamp,p_x,..." without '#'
        header_skipped = true;
        out.report.notes.push_back("line " + std::to_string(lines.line()) + " taken as a header");
        continue;
      }
      std::size_t bad = 0;
      double d;
      while (bad < toks.size() && detail::parse_double(toks[bad], d)) ++bad;
      throw_input_error(here, "expected a number in column " + std::to_string(bad + 1) +
                                  ", found " + quote(bad < toks.size() ? toks[bad] : ""));
    }
    if (format == TrajectoryFormat::Auto)
      format = detect_format(toks, v, commas, here, out.report.notes);
    ++rows;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    double stamp = 0;
    if (!row_pose(format, toks, v, commas, here, stamp, p, q)) {
      ++out.report.dropped_non_finite;
      continue;
    }
    if (!std::isfinite(stamp) || !p.allFinite() || !q.coeffs().allFinite()) {
      ++out.report.dropped_non_finite;
      continue;
    }
    if (q.norm() < 1e-9) throw_input_error(here, "zero quaternion, expected a unit quaternion");
    if (format == TrajectoryFormat::Kitti) {
      tr.push_back(p, q);
    } else {
      tr.push_back(stamp, p, q);
      // Integral stamps that may be nanoseconds: keep an exact conversion (doubles hold
      // nanosecond epochs only to ~256 ns).
      std::int64_t ns;
      if (parse_integral(toks[0], ns) && ns > 0) {
        ns_seconds.push_back(static_cast<double>(ns / 1000000000) +
                             static_cast<double>(ns % 1000000000) * 1e-9);
      } else {
        ns_seconds.push_back(stamp * 1e-9);
      }
    }
  }
  if (rows == 0)
    throw_input_error({source, lines.line(), UINT64_MAX},
                      bytes.empty() ? "empty file: expected trajectory poses" : "no poses found");
  if (tr.empty())
    throw_input_error({source, lines.line(), UINT64_MAX},
                      "every one of the " + std::to_string(rows) +
                          " poses has a value that is not finite: no poses left");
  out.report.poses_in_file = rows;
  out.report.format = std::string(to_string(format));
  tr.source_format = out.report.format;
  finish_stamps(out, format, rows, ns_seconds, source, kitti_times, times_source);
  return out;
}

TrajectoryData read_trajectory(const std::filesystem::path& path,
                               const TrajectoryReadOptions& opt) {
  const std::string bytes = read_file(path);
  std::string times;
  if (!opt.kitti_times.empty()) times = read_file(opt.kitti_times);
  return parse_trajectory(bytes, path.string(), opt.format, times, opt.kitti_times.string());
}

bool is_trajectory_file(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".ply" || ext == ".pcd" || ext == ".off") return false;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  std::ifstream in(path, std::ios::binary);
  std::string head(64 * 1024, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  if (head.size() == 64 * 1024)
    head.resize(head.rfind('\n') == std::string::npos ? 0 : head.rfind('\n') + 1);
  return looks_like_trajectory(head);
}

bool looks_like_trajectory(std::string_view bytes) {
  detail::LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> toks;
  std::vector<double> v;
  // Rows with a value that is not finite are skipped, as the reader drops them; of the others
  // nine in ten must fit one format (one bad row does not make a trajectory a cloud).
  std::size_t rows = 0, examined = 0;
  std::array<std::size_t, 4> fits{};
  bool header = false;
  while (examined < 50 && lines.next(line)) {
    if (is_comment(line)) continue;
    bool commas = false;
    const bool numeric = numeric_row(line, toks, v, commas);
    if (!numeric) {
      if (rows == 0 && !header) {  // one header line, as the reader allows
        header = true;
        continue;
      }
      return false;
    }
    ++rows;
    if (!std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); })) continue;
    ++examined;
    ++fits[static_cast<std::size_t>(row_format(toks, v, commas))];
  }
  const std::size_t best = std::max({fits[1], fits[2], fits[3]});
  static_assert(static_cast<int>(TrajectoryFormat::Auto) == 0);
  return best >= 2 && 10 * best >= 9 * examined;
}

std::string serialize(const Trajectory& tr, TrajectoryFormat format) {
  tr.validate();
  std::string s;
  auto num = [&](double x) { detail::append_number(s, x, ScalarType::Float64); };
  if (format == TrajectoryFormat::Tum || format == TrajectoryFormat::Auto) {
    s = "# timestamp tx ty tz qx qy qz qw\n";
    for (std::size_t i = 0; i < tr.size(); ++i) {
      const auto& p = tr.positions[i];
      const auto& q = tr.orientations[i];
      num(tr.has_stamps() ? tr.stamps[i] : static_cast<double>(i));
      for (double x : {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()}) {
        s += ' ';
        num(x);
      }
      s += '\n';
    }
  } else if (format == TrajectoryFormat::Euroc) {
    s = "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []\n";
    for (std::size_t i = 0; i < tr.size(); ++i) {
      const auto& p = tr.positions[i];
      const auto& q = tr.orientations[i];
      s += std::to_string(static_cast<long long>(
          std::llround((tr.has_stamps() ? tr.stamps[i] : static_cast<double>(i)) * 1e9)));
      for (double x : {p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z()}) {
        s += ',';
        num(x);
      }
      s += '\n';
    }
  } else {
    for (std::size_t i = 0; i < tr.size(); ++i) {
      const Eigen::Matrix3d R = tr.orientations[i].toRotationMatrix();
      const auto& p = tr.positions[i];
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
          num(R(r, c));
          s += ' ';
        }
        num(p[r]);
        s += r == 2 ? '\n' : ' ';
      }
    }
  }
  return s;
}

void write_trajectory(const std::filesystem::path& path, const Trajectory& traj,
                      TrajectoryFormat format, const std::vector<std::filesystem::path>& inputs) {
  ensure_not_input(path, inputs);
  write_file_atomic(path, serialize(traj, format));
}

}  // namespace slampost::io
