// The sweep's rows: JSON lines, the resumable log (append + fsync, a partial last line cut on
// resume), the final table and its CSV / JSON forms.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>

#include "common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

using detail::fnv;
using detail::hex64;
using detail::kFnvBasis;
using detail::num;

std::string row_to_json(const Row& r) {
  nlohmann::ordered_json j;
  j["combination"] = r.combination;
  j["id"] = r.id;
  j["dataset"] = r.dataset;
  j["chain"] = nlohmann::ordered_json::array();
  for (const auto& c : r.chain) j["chain"].push_back({{"method", c.method}, {"params", c.params}});
  j["input_points"] = r.input_points;
  j["filtered_points"] = r.filtered_points;
  j["points"] = r.points;
  j["evaluated"] = r.evaluated;
  j["deviation_pct"] = r.deviation_pct;
  j["accuracy_mean"] = r.accuracy_mean;
  j["completeness_mean"] = r.completeness_mean;
  j["chamfer"] = r.chamfer;
  j["per_tau"] = r.per_tau;
  if (r.study) {  // absent in rows without it (and in logs written before it)
    j["study_deviation_pct"] = r.study_deviation_pct;
    j["study_matched_share"] = r.study_matched_share;
  }
  j["removed_labelled_outliers"] = r.removed_labelled_outliers;
  j["seconds_filter"] = r.seconds_filter;
  j["seconds_upsample"] = r.seconds_upsample;
  j["seconds_eval"] = r.seconds_eval;
  return j.dump();
}

namespace {
/// A count: a JSON unsigned integer (nlohmann's get<size_t> of a float or negative number is
/// undefined beyond its range, and a count written by slampost is always an integer).
std::size_t count_at(const nlohmann::json& j, const char* key) {
  const auto& v = j.at(key);
  if (!v.is_number_unsigned())
    throw InputError(std::string("'") + key + "' is not a count (a non-negative integer)");
  return v.get<std::size_t>();
}
}  // namespace

Row row_from_json(std::string_view line) {
  Row r;
  try {
    const auto j = nlohmann::json::parse(line);
    r.combination = count_at(j, "combination");
    r.id = j.at("id").get<std::string>();
    r.dataset = j.at("dataset").get<std::string>();
    for (const auto& c : j.at("chain"))
      r.chain.push_back({c.at("method").get<std::string>(), c.at("params").get<std::string>()});
    r.input_points = count_at(j, "input_points");
    r.filtered_points = count_at(j, "filtered_points");
    r.points = count_at(j, "points");
    r.evaluated = j.at("evaluated").get<bool>();
    r.deviation_pct = j.at("deviation_pct").get<double>();
    r.accuracy_mean = j.at("accuracy_mean").get<double>();
    r.completeness_mean = j.at("completeness_mean").get<double>();
    r.chamfer = j.at("chamfer").get<double>();
    r.per_tau = j.at("per_tau").get<std::vector<metrics::TauScores>>();
    if (j.contains("study_deviation_pct")) {
      r.study = true;
      r.study_deviation_pct = j.at("study_deviation_pct").get<std::array<double, 4>>();
      r.study_matched_share = j.at("study_matched_share").get<double>();
    }
    r.removed_labelled_outliers = count_at(j, "removed_labelled_outliers");
    r.seconds_filter = j.at("seconds_filter").get<double>();
    r.seconds_upsample = j.at("seconds_upsample").get<double>();
    r.seconds_eval = j.at("seconds_eval").get<double>();
  } catch (const std::exception& e) {
    throw InputError(std::string("not a sweep row: ") + e.what());
  }
  return r;
}

namespace {
std::string header_line(const std::string& fingerprint) {
  nlohmann::ordered_json j;
  j["slampost_sweep"] = 1;
  j["fingerprint"] = hex64(fnv(kFnvBasis, fingerprint.data(), fingerprint.size()));
  return j.dump() + "\n";
}

/// A logged row must be a combination of the plan, with the plan's id for it.
void check_row(const Row& r, const SweepPlan& plan, const std::string& where) {
  const std::size_t n = plan.combinations();
  if (r.combination >= n)
    throw InputError(where + ": row of combination " + std::to_string(r.combination) +
                     ", which is not in this plan (combinations 0 .. " + std::to_string(n - 1) +
                     "): remove the line, or the log and resume from scratch");
  if (const std::string id = plan.id(r.combination); r.id != id)
    throw InputError(where + ": combination " + std::to_string(r.combination) + " is '" + id +
                     "' in this plan, the row says '" + r.id + "': remove the line");
}

/// Parses a log's text: rows of its complete lines; `complete` = bytes up to the last newline.
std::vector<Row> parse_log(const std::string& text, const std::string& path,
                           const std::string& fingerprint, std::size_t& complete,
                           const SweepPlan* plan = nullptr) {
  const std::size_t last = text.rfind('\n');
  complete = last == std::string::npos ? 0 : last + 1;
  // A log starts with its header line; only a prefix of it (a kill during the first write) may
  // stand alone. Anything else is not a log and is never truncated.
  const std::string head = header_line(fingerprint.empty() ? std::string() : fingerprint);
  const std::string_view magic = "{\"slampost_sweep\":";
  const std::size_t probe = std::min(text.size(), magic.size());
  if (std::string_view(text).substr(0, probe) != magic.substr(0, probe) ||
      (complete == 0 && !fingerprint.empty() &&
       std::string_view(head).substr(0, text.size()) != text))
    throw InputError(path +
                     ": is not a slampost sweep log (its first bytes are not the log's header "
                     "line): remove it or choose another --out");
  std::vector<Row> rows;
  std::size_t pos = 0, line = 0;
  while (pos < complete) {
    const std::size_t e = text.find('\n', pos);
    const std::string_view l(text.data() + pos, e - pos);
    ++line;
    if (line == 1) {
      if (!fingerprint.empty() && std::string(l) + "\n" != header_line(fingerprint))
        throw ParameterError(path +
                             ": this log was written by another sweep configuration (remove it or "
                             "choose another --out)");
    } else {
      try {
        rows.push_back(row_from_json(l));
      } catch (const InputError& err) {
        throw InputError(path + ":" + std::to_string(line) + ": " + err.what());
      }
      if (plan) check_row(rows.back(), *plan, path + ":" + std::to_string(line));
    }
    pos = e + 1;
  }
  if (line == 0 && complete == 0 && !text.empty() && !fingerprint.empty())
    return rows;  // only a partial header: treated as empty
  return rows;
}

void write_all(int fd, const std::string& s, const std::string& what) {
  std::size_t done = 0;
  while (done < s.size()) {
    const ssize_t w = ::write(fd, s.data() + done, s.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw InputError(what + ": write failed: " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) throw InputError(what + ": fsync failed: " + std::strerror(errno));
}
}  // namespace

RowLog::RowLog(const std::filesystem::path& path, const std::string& fingerprint, bool resume,
               const SweepPlan* plan) {
  const std::string p = path.string();
  const bool exists = std::filesystem::exists(path);
  if (exists && !resume)
    throw ParameterError(p +
                         " already exists: use --resume to continue that sweep, or another --out");
  if (exists) {
    const std::string text = io::read_file(path);
    std::size_t complete = 0;
    existing_ = parse_log(text, p, fingerprint, complete, plan);
    dropped_ = text.size() - complete;
    fd_ = ::open(p.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd_ < 0) throw InputError(p + ": cannot open for appending: " + std::strerror(errno));
    if (::ftruncate(fd_, static_cast<off_t>(complete)) != 0 || ::lseek(fd_, 0, SEEK_END) < 0)
      throw InputError(p + ": cannot cut the partial last line: " + std::strerror(errno));
    if (complete == 0) write_all(fd_, header_line(fingerprint), p);
  } else {
    fd_ = ::open(p.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd_ < 0) throw InputError(p + ": cannot create: " + std::strerror(errno));
    write_all(fd_, header_line(fingerprint), p);
  }
}

RowLog::~RowLog() {
  if (fd_ >= 0) ::close(fd_);
}

void RowLog::append(const std::vector<Row>& rows) {
  std::string s;
  for (const auto& r : rows) s += row_to_json(r) + "\n";
  write_all(fd_, s, "sweep log");
}

std::vector<Row> parse_row_log(std::string_view text, const std::string& source,
                               const std::string& fingerprint) {
  std::size_t complete = 0;
  return parse_log(std::string(text), source, fingerprint, complete);
}

std::vector<Row> read_row_log(const std::filesystem::path& path, const std::string& fingerprint) {
  std::size_t complete = 0;
  return parse_log(io::read_file(path), path.string(), fingerprint, complete);
}

std::vector<Row> final_table(std::vector<Row> rows, std::size_t combinations) {
  std::stable_sort(rows.begin(), rows.end(),
                   [](const Row& a, const Row& b) { return a.combination < b.combination; });
  std::vector<Row> out;
  for (auto& r : rows) {
    if (r.combination >= combinations)
      throw InputError("sweep row " + std::to_string(r.combination) + " is not in this plan");
    if (!out.empty() && out.back().combination == r.combination) {
      if (out.back().id != r.id)
        throw InputError("two different rows for combination " + std::to_string(r.combination));
      continue;  // the same combination twice (cannot happen with --resume; keep the first)
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::string rows_csv(const std::vector<Row>& rows, const SweepConfig& config) {
  const std::vector<double>& taus = config.evaluate.taus;
  std::string s = "combination,id,dataset";
  for (const auto& slot : config.chain) {
    s += ',';
    s += slot.column;
    s += ',';
    s += slot.params_column;
  }
  s += ",input_points,filtered_points,points,deviation_pct,accuracy_mean,completeness_mean,chamfer";
  for (double t : taus) {
    const std::string n = num(t);
    s += ",precision@" + n + ",recall@" + n + ",fscore@" + n;
  }
  s += ",removed_labelled_outliers,seconds_filter,seconds_upsample,seconds_eval";
  // The study's projective deviation, last (the columns before keep their places), when a row
  // has it.
  const bool study = std::any_of(rows.begin(), rows.end(), [](const Row& r) { return r.study; });
  if (study)
    s += ",study_deviation_pct,study_deviation_x_pct,study_deviation_y_pct,study_deviation_z_pct,"
         "study_matched_share";
  s += "\n";
  char b[64];
  auto g = [&](double v) {
    std::snprintf(b, sizeof b, ",%.9g", v);
    s += b;
  };
  for (const auto& r : rows) {
    s += std::to_string(r.combination) + ",\"" + r.id + "\"," + r.dataset;
    for (const auto& c : r.chain) {
      s += ',';
      s += c.method;
      s += ',';
      s += c.params;
    }
    for (std::size_t v : {r.input_points, r.filtered_points, r.points}) {
      s += ',';
      s += std::to_string(v);
    }
    if (r.evaluated) {
      for (double v : {r.deviation_pct, r.accuracy_mean, r.completeness_mean, r.chamfer}) g(v);
      for (std::size_t i = 0; i < taus.size(); ++i) {
        if (i < r.per_tau.size()) {
          g(r.per_tau[i].precision);
          g(r.per_tau[i].recall);
          g(r.per_tau[i].fscore);
        } else {
          s += ",,,";
        }
      }
    } else {
      s += ",,,,";
      for (std::size_t i = 0; i < taus.size(); ++i) s += ",,,";
    }
    s += ',';
    s += std::to_string(r.removed_labelled_outliers);
    for (double v : {r.seconds_filter, r.seconds_upsample, r.seconds_eval}) g(v);
    if (study) {
      if (r.study) {
        for (double v : r.study_deviation_pct) g(v);
        g(r.study_matched_share);
      } else {
        s += ",,,,,";
      }
    }
    s += "\n";
  }
  return s;
}

std::string rows_json(const std::vector<Row>& rows) {
  std::string s = "[\n";
  for (std::size_t i = 0; i < rows.size(); ++i)
    s += "  " + row_to_json(rows[i]) + (i + 1 < rows.size() ? ",\n" : "\n");
  return s + "]\n";
}

}  // namespace slampost::pipeline
