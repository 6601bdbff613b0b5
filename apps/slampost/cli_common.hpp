#pragma once
// Shared helpers of the slampost CLI (argument handling and printing only; no computation).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "slampost/core/point_cloud.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/stage.hpp"

namespace slampost::cli {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

struct Globals {
  bool json_out = false;
  int threads = 0;
  bool quiet = false;
};

/// A subcommand defined in its own file: `run` is called when `app` was selected.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

/// Adds --json/--threads/--quiet to a subcommand (they are accepted before or after it).
void add_globals(CLI::App* sub, Globals& g);

/// Every integer option of `app` and its subcommands takes decimal digits only (a leading '-'
/// for signed ones) that fit its type: CLI11 reads them with strtoull/strtoll base 0, which took
/// "-1" and 2^64 as 2^64 - 1 and "010" as 8. Leading zeros are dropped.
void strict_integers(CLI::App& app);
/// Every option of `app` and its subcommands whose help does not say its default gets
/// " (default VALUE)" from the value it was declared with (`app.option_defaults()` must capture
/// defaults before the options are added); flags and empty defaults stay as they are.
void help_shows_defaults(CLI::App& app);

double since(std::chrono::steady_clock::time_point t0);
json vec3(const Eigen::Vector3f& v);
json report_json(const io::ReadReport& r);
void print_notes(const Globals& g, const std::string& file, const std::vector<std::string>& notes);
/// The values of every --format / --*-format option, and of --up.
inline const std::vector<std::string> kTrajectoryFormats{"auto", "tum", "kitti", "euroc"};
inline const std::vector<std::string> kUpAxes{"+x", "-x", "+y", "-y", "+z", "-z", "x", "y", "z"};

/// liboctomap reports its reads and writes on stderr (C stdio): while one of these lives, stderr
/// goes to /dev/null, so that stderr keeps slampost's own messages.
class QuietStderr {
 public:
  QuietStderr();
  ~QuietStderr();
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_ = -1, null_ = -1;
};

/// A trajectory file read in `format` (its own option), else `fallback` (the shared --format),
/// with a KITTI times file when `times` is not empty. The reader's notes are not printed.
io::TrajectoryData read_trajectory_arg(const std::string& file, const std::string& format,
                                       const std::string& fallback, const std::string& times);
void emit(const Globals& g, const json& j, const std::string& human);
io::CloudData load(const Globals& g, const fs::path& p);
/// The same for a map argument: a cloud file or a sparse model (with its keyframes).
io::MapData load_map(const Globals& g, const fs::path& p);
io::Encoding encoding_from_flags(bool ascii, bool binary, bool compressed, bool big_endian);
/// Sets a stage parameter from a command-line option; a bad value is a ParameterError that
/// names the option ("--k: 0 is outside [1, 100000]").
void set_stage_option(pipeline::Stage& s, const char* param, const char* flag,
                      pipeline::ParamValue v);

/// Ground-truth label scoring when the cloud carries "is_outlier" (simulated maps); null otherwise.
json label_scores(const PointCloud& c, const filters::FilterResult& r);

/// A progress bar on stderr for work in `total` steps: redrawn in place on a terminal
/// ("[#####.....] 3/6 upsample  1.2 s", with the ETA when asked), lines otherwise (logs).
/// A step with a new label is always shown; with an unchanged label the bar is redrawn at most
/// twice a second on a terminal and every 10 s in a log. Silent when disabled.
class ProgressBar {
 public:
  ProgressBar(bool enabled, std::size_t total, bool eta = false);
  /// Enabled unless --quiet or --json.
  ProgressBar(const Globals& g, std::size_t total, bool eta = false)
      : ProgressBar(!g.quiet && !g.json_out, total, eta) {}
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  /// `done` steps of `total` are complete; `label` names the one in progress.
  void update(std::size_t done, const std::string& label = "");
  /// `n` more steps are complete.
  void add(std::size_t n) { update(done_ + n, label_); }
  /// Completes the bar (and ends its line on a terminal).
  void finish(const std::string& label = "done");

 private:
  bool on_ = false, tty_ = false, eta_ = false, open_ = false, shown_ = false;
  std::size_t total_ = 0, done_ = 0;
  std::string label_;
  std::chrono::steady_clock::time_point t0_, last_;
};

/// "12s", "3m05s", "1h02m"; "?" when not finite.
std::string duration_text(double seconds);

// Commands defined in their own files (cmd_*.cpp), registered in main.cpp.
Command add_info_command(CLI::App& app, Globals& g);
Command add_convert_command(CLI::App& app, Globals& g);
Command add_generate_command(CLI::App& app, Globals& g);
Command add_filter_command(CLI::App& app, Globals& g);
Command add_align_command(CLI::App& app, Globals& g);
Command add_eval_command(CLI::App& app, Globals& g);
Command add_upsample_command(CLI::App& app, Globals& g);
Command add_simulate_command(CLI::App& app, Globals& g);
Command add_process_command(CLI::App& app, Globals& g);
Command add_sweep_command(CLI::App& app, Globals& g);
Command add_render_command(CLI::App& app, Globals& g);
Command add_grid_command(CLI::App& app, Globals& g);
Command add_report_command(CLI::App& app, Globals& g);
Command add_mesh_command(CLI::App& app, Globals& g);

}  // namespace slampost::cli
