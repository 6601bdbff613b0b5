#pragma once
/// @file process_folder.hpp
/// The folder `slampost process --out DIR` writes, written by the library so that the CLI and
/// Python's `process(..., out=DIR)` write the same files (issue 49 item 4): map.ply,
/// removed.ply, stage_NN_<name>.ply (outputs.stages), map.bt and map.ot (the OctoMap), map.pgm
/// and map.yaml (a ground robot's grid), paths.json (the planner's check), summary.json and
/// report.html. docs/PIPELINE.md lists what each holds.
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/pipeline/pipeline.hpp"

namespace slampost::report {

struct ProcessFolderParams {
  /// The files the run read: never written over (io::WriteOptions::inputs).
  std::vector<std::filesystem::path> inputs;
  /// The summary's "input" object (where the map, trajectories, reference and camera came from,
  /// absolute paths and formats), so that `slampost report DIR` can read them again.
  nlohmann::ordered_json input = nlohmann::ordered_json::object();
  bool report = true;  ///< write report.html
  /// When the run started: summary.json's seconds_total counts from it.
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  Parallel parallel;
};

/// The names a process folder may hold for `config` (io::check_output_folder checks them before
/// any work; "stage_*" with outputs.stages).
std::vector<std::string> process_folder_files(const pipeline::Config& config);

/// Writes the process folder `out` (created if missing) of `result`, run on `inputs` with
/// `config`: every file atomically, summary.json before report.html (a report that fails leaves
/// the summary). A folder that holds an earlier run keeps this run's files only: the names of
/// process_folder_files (and any stage_*.ply) that this run does not write are removed first
/// (an input among them never is), and the summary says so in "replaced": {"earlier_run":
/// summary.json was there, "removed": [names]}. Returns the summary as written.
nlohmann::ordered_json write_process_folder(const std::filesystem::path& out,
                                            const pipeline::Inputs& inputs,
                                            const pipeline::Result& result,
                                            const pipeline::Config& config,
                                            const ProcessFolderParams& params);

}  // namespace slampost::report
