#pragma once
// Test helper shared by the sweep tests: every unit of a plan in one process.
#include <filesystem>
#include <vector>

#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::test {

/// The final table of a whole plan run by one SweepRunner (`counts`: what it computed).
inline std::vector<pipeline::Row> run_all(const pipeline::SweepPlan& plan, int threads,
                                          pipeline::SweepCounts* counts = nullptr) {
  pipeline::SweepRunner runner(plan, Parallel{threads});
  std::vector<pipeline::Row> rows;
  for (const auto& u : pipeline::work_units(plan, 1))
    runner.run_unit(
        u, [](std::size_t) { return false; },
        [&](std::vector<pipeline::Row>&& b) {
          for (auto& r : b) rows.push_back(std::move(r));
        });
  if (counts) *counts = runner.counts();
  return pipeline::final_table(std::move(rows), plan.combinations());
}

/// `process`'s inputs read back from a folder of sim::write_sim_outputs: the map, keyframes,
/// ground truth and reference.
inline pipeline::Inputs read_sim_inputs(const std::filesystem::path& dir) {
  pipeline::Inputs in;
  in.map = io::read_cloud(dir / "map.ply").cloud;
  in.keyframes = io::read_trajectory(dir / "keyframes.txt").trajectory;
  in.groundtruth = io::read_trajectory(dir / "groundtruth_trajectory.txt").trajectory;
  in.reference = io::read_mesh(dir / "reference.ply").mesh;
  return in;
}

}  // namespace slampost::test
