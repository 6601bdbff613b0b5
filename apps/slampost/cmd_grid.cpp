// slampost grid: a 2D occupancy grid (ROS map_server / Nav2 map.pgm + map.yaml) from an OctoMap
// .bt or .ot (argument handling and printing only).
#include <algorithm>
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/octomap/occupancy.hpp"

namespace slampost::cli {

namespace {

struct GridArgs {
  std::string input, output, up = "+z";
  double band_min = 0, band_max = 0, inflate = 0;
  std::size_t max_cells = octo::GridParams{}.max_cells;
};

int run_grid(const Globals& g, const GridArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path yaml(a.output);
  if (yaml.extension() != ".yaml" && yaml.extension() != ".yml")
    throw ParameterError(
        "-o/--output names the map_server YAML (map.yaml); the .pgm is written "
        "beside it");
  fs::path pgm = yaml;
  pgm.replace_extension(".pgm");
  io::check_outputs(std::vector<fs::path>{yaml, pgm}, std::vector<fs::path>{a.input});
  octo::GridParams p;
  p.up = up_axis_from_string(a.up);
  p.band_min = a.band_min;
  p.band_max = a.band_max;
  p.inflation = a.inflate;
  p.max_cells = a.max_cells;
  const octo::OccupancyMap map = [&] {
    const QuietStderr quiet;
    return octo::OccupancyMap::read(a.input);
  }();
  const octo::OccupancyGrid grid = octo::project_grid(map, p);
  if (grid.width == 0) {
    const octo::OccupancyStats st = map.stats();
    const int k = up_index(p.up);
    const double s = up_sign(p.up), h0 = s * st.bbox_min[k], h1 = s * st.bbox_max[k];
    throw InputError(a.input + ": no known cell lies in the height band " +
                     std::to_string(a.band_min) + " .. " + std::to_string(a.band_max) + " along " +
                     a.up + "; the octree's known cells span heights " +
                     std::to_string(std::min(h0, h1)) + " .. " + std::to_string(std::max(h0, h1)));
  }
  octo::write_grid(grid, yaml, {a.input});
  json j = {{"input", a.input},
            {"yaml", yaml.string()},
            {"pgm", pgm.string()},
            {"resolution", grid.resolution},
            {"width", grid.width},
            {"height", grid.height},
            {"origin", {grid.origin_u, grid.origin_v}},
            {"up", a.up},
            {"band", {a.band_min, a.band_max}},
            {"inflation", a.inflate},
            {"occupied", grid.occupied},
            {"free", grid.free},
            {"unknown", grid.unknown},
            {"inflated", grid.inflated},
            {"seconds", since(t0)}};
  char b[512];
  std::snprintf(b, sizeof b,
                "%s: %zu x %zu cells of %g (origin %g, %g): %zu occupied (%zu by inflation), %zu "
                "free, %zu unknown\n",
                yaml.string().c_str(), grid.width, grid.height, grid.resolution, grid.origin_u,
                grid.origin_v, grid.occupied, grid.inflated, grid.free, grid.unknown);
  emit(g, j, b);
  return 0;
}

}  // namespace

Command add_grid_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<GridArgs>();
  CLI::App* c = app.add_subcommand(
      "grid", "A 2D occupancy grid for ROS map_server / Nav2 (map.pgm + map.yaml) from an OctoMap");
  c->add_option("octomap", a->input, "OctoMap file (.bt or .ot)")->required();
  c->add_option("-o,--output", a->output, "map_server YAML to write (the .pgm goes beside it)")
      ->required();
  c->add_option("--band-min", a->band_min,
                "Lowest height (along --up, map units): cells reaching no higher are ignored")
      ->required();
  c->add_option("--band-max", a->band_max,
                "Highest height: cells starting above it are ignored (a robot's top)")
      ->required();
  c->add_option("--up", a->up, "The world axis that points up: +z (default), -y (KITTI), ...")
      ->check(CLI::IsMember(kUpAxes));
  c->add_option("--inflate", a->inflate, "Grow obstacles by this radius (map units; 0: none)")
      ->default_val(0.0);
  c->add_option("--max-cells", a->max_cells,
                "The most cells the grid may have (default 1e8, about 100 MB): its size is "
                "computed first")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 40));
  c->footer(
      "A column is occupied when an occupied cell of the band lies in it, free when the rays "
      "carved a cell of the band and none is occupied, unknown (205) otherwise.\n"
      "Example:\n  slampost grid result/map.bt --band-min 0.1 --band-max 0.6 -o nav/map.yaml");
  add_globals(c, g);
  return Command{c, [a, &g] { return run_grid(g, *a); }};
}

}  // namespace slampost::cli
