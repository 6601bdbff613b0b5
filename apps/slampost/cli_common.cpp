// Shared helpers of the slampost CLI.
#include "cli_common.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "slampost/core/error.hpp"
#include "slampost/filters/labels.hpp"

namespace slampost::cli {

void add_globals(CLI::App* sub, Globals& g) {
  sub->add_flag("--json", g.json_out, "Print one JSON object on stdout");
  sub->add_option("--threads", g.threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, Parallel::kMaxThreads));
  sub->add_flag("-q,--quiet", g.quiet, "No human-readable output on stderr");
}

namespace {

/// The check of strict_integers for one option ("UINT" or "INT").
CLI::Validator decimal_integer(bool is_signed) {
  return CLI::Validator(
      [is_signed](std::string& v) -> std::string {
        const bool negative = is_signed && !v.empty() && v[0] == '-';
        std::string digits = v.substr(negative ? 1 : 0);
        if (digits.empty() ||
            !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
          return "'" + v + "' is not a " + (is_signed ? "" : "non-negative ") + "decimal integer";
        digits.erase(0, std::min(digits.find_first_not_of('0'), digits.size() - 1));
        // The largest magnitudes: 2^64 - 1 unsigned, 2^63 - 1 (2^63 negative) signed.
        const std::string limit = !is_signed ? "18446744073709551615"
                                  : negative ? "9223372036854775808"
                                             : "9223372036854775807";
        if (digits.size() > limit.size() || (digits.size() == limit.size() && digits > limit))
          return v + " does not fit a 64-bit " + (is_signed ? "signed" : "unsigned") + " integer";
        v = (negative ? "-" : "") + digits;
        return {};
      },
      "", "decimal integer");
}

}  // namespace

void strict_integers(CLI::App& app) {
  for (CLI::Option* o : app.get_options()) {
    const std::string t = o->get_type_name();
    const std::string head = t.substr(0, t.find(':'));
    if (head == "UINT" || head == "INT") o->transform(decimal_integer(head == "INT"));
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) strict_integers(*sub);
}

void help_shows_defaults(CLI::App& app) {
  for (CLI::Option* o : app.get_options()) {
    const std::string def = o->get_default_str();
    o->default_str("");  // one place for it, the description: no "=value" after the type
    if (o->get_type_size() == 0 || def.empty() || def == "[]" || o->get_name() == "--help")
      continue;
    const std::string& d = o->get_description();
    if (d.find("default") == std::string::npos) o->description(d + " (default " + def + ")");
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    help_shows_defaults(*sub);
}

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

json vec3(const Eigen::Vector3f& v) {
  return json::array({v.x(), v.y(), v.z()});
}

json report_json(const io::ReadReport& r) {
  json j;
  j["format"] = r.format;
  j["encoding"] = r.encoding;
  j["points_in_file"] = r.points_in_file;
  j["dropped_non_finite"] = r.dropped_non_finite;
  if (r.height > 1) {
    j["width"] = r.width;
    j["height"] = r.height;
  }
  if (r.faces) j["faces"] = r.faces;
  j["notes"] = r.notes;
  return j;
}

ProgressBar::ProgressBar(bool enabled, std::size_t total, bool eta)
    : on_(enabled),
      tty_(isatty(STDERR_FILENO) != 0),
      eta_(eta),
      total_(std::max<std::size_t>(total, 1)),
      t0_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
  if (open_) std::cerr << "\n" << std::flush;
}

std::string duration_text(double s) {
  char b[32];
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60)
    std::snprintf(b, sizeof b, "%.0fs", s);
  else if (s < 3600)
    std::snprintf(b, sizeof b, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  else
    std::snprintf(b, sizeof b, "%dh%02dm", static_cast<int>(s) / 3600,
                  (static_cast<int>(s) % 3600) / 60);
  return b;
}

void ProgressBar::update(std::size_t done, const std::string& label) {
  done_ = std::min(done, total_);
  const bool new_label = label != label_ || !shown_;
  label_ = label;
  if (!on_) return;
  const auto now = std::chrono::steady_clock::now();
  const double gap = std::chrono::duration<double>(now - last_).count();
  if (!new_label && done_ < total_ && gap < (tty_ ? 0.5 : 10.0)) return;
  last_ = now;
  shown_ = true;
  const double el = since(t0_);
  std::string tail;
  if (eta_) {
    const double f = static_cast<double>(done_) / static_cast<double>(total_);
    tail = ", ETA " + (f > 0 ? duration_text(el * (1 - f) / f) : std::string("?"));
  }
  char line[256];
  if (!tty_) {
    std::snprintf(line, sizeof line, "[%zu/%zu] %s (%s elapsed%s)\n", done_, total_, label_.c_str(),
                  duration_text(el).c_str(), tail.c_str());
    std::cerr << line << std::flush;
    return;
  }
  constexpr std::size_t kWidth = 24;
  const std::size_t fill = done_ * kWidth / total_;
  const std::string bar = std::string(fill, '#') + std::string(kWidth - fill, '.');
  std::snprintf(line, sizeof line, "\r[%s] %zu/%zu %-38.38s %6.1f s%s   ", bar.c_str(), done_,
                total_, label_.c_str(), el, tail.c_str());
  std::cerr << line << std::flush;
  open_ = true;
}

void ProgressBar::finish(const std::string& label) {
  update(total_, label);
  if (open_) std::cerr << "\n" << std::flush;
  open_ = false;
  on_ = false;
}

void print_notes(const Globals& g, const std::string& file, const std::vector<std::string>& notes) {
  if (g.quiet) return;
  for (const auto& n : notes) std::cerr << "note: " << file << ": " << n << "\n";
}

QuietStderr::QuietStderr() {
  std::fflush(stderr);
  saved_ = ::dup(2);
  null_ = ::open("/dev/null", O_WRONLY);
  if (saved_ >= 0 && null_ >= 0) ::dup2(null_, 2);
}

QuietStderr::~QuietStderr() {
  std::fflush(stderr);
  if (saved_ >= 0) ::dup2(saved_, 2), ::close(saved_);
  if (null_ >= 0) ::close(null_);
}

io::TrajectoryData read_trajectory_arg(const std::string& file, const std::string& format,
                                       const std::string& fallback, const std::string& times) {
  io::TrajectoryReadOptions o;
  o.format = io::trajectory_format_from_string(format.empty() ? fallback : format);
  o.kitti_times = times;
  return io::read_trajectory(file, o);
}

void emit(const Globals& g, const json& j, const std::string& human) {
  if (g.json_out)
    std::cout << j.dump(2) << std::endl;
  else if (!g.quiet)
    std::cerr << human;
}

namespace {
void print_read_notes(const Globals& g, const fs::path& p, const io::ReadReport& r) {
  print_notes(g, p.string(), r.notes);
  if (r.dropped_non_finite && !g.quiet)
    std::cerr << "note: " << p.string() << ": dropped " << r.dropped_non_finite
              << " non-finite points\n";
}
}  // namespace

io::CloudData load(const Globals& g, const fs::path& p) {
  io::CloudData d = io::read_cloud(p, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  print_read_notes(g, p, d.report);
  return d;
}

io::MapData load_map(const Globals& g, const fs::path& p) {
  io::MapData d = io::read_map(p, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  print_read_notes(g, p, d.report);
  return d;
}

io::Encoding encoding_from_flags(bool ascii, bool binary, bool compressed, bool big_endian) {
  if (ascii) return io::Encoding::Ascii;
  if (compressed) return io::Encoding::BinaryCompressed;
  if (big_endian) return io::Encoding::BinaryBigEndian;
  if (binary) return io::Encoding::Binary;
  return io::Encoding::Default;
}

void set_stage_option(pipeline::Stage& s, const char* param, const char* flag,
                      pipeline::ParamValue v) {
  for (const pipeline::ParamSpec& p : s.spec().params)
    if (p.name == param) {
      const std::string problem = pipeline::check_value(p, v);
      if (!problem.empty()) throw ParameterError(std::string(flag) + ": " + problem);
    }
  s.set(param, std::move(v));
}

json label_scores(const PointCloud& c, const filters::FilterResult& r) {
  const filters::LabelScores l = filters::score_removal(c, r.removed);
  if (!l.labelled) return nullptr;
  json j;
  j["labelled_outliers"] = l.outliers;
  j["removed_labelled_outliers"] = l.removed_outliers;
  j["precision"] = l.precision;
  j["recall"] = l.recall;
  return j;
}

}  // namespace slampost::cli
