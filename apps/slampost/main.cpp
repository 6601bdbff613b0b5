// slampost command-line tool: registers the commands (one cmd_<name>.cpp each) and maps errors
// to exit codes. Parsing, calling the library and printing live in the command files.
#include <cstdlib>
#include <exception>
#include <iostream>
#include <new>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"

using namespace slampost;
using namespace slampost::cli;

int main(int argc, char** argv) {
  Globals g;
  CLI::App app{"slampost: post-processing of sparse visual-SLAM point-cloud maps", "slampost"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "slampost 0.1.0");
  app.add_flag("--json", g.json_out, "Print one JSON object on stdout (human text goes to stderr)");
  app.add_option("--threads", g.threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, Parallel::kMaxThreads));
  app.add_flag("-q,--quiet", g.quiet, "No human-readable output on stderr");
  app.option_defaults()->always_capture_default();  // help_shows_defaults reads them

  const std::vector<Command> commands = {
      add_info_command(app, g),     add_convert_command(app, g),  add_generate_command(app, g),
      add_filter_command(app, g),   add_align_command(app, g),    add_eval_command(app, g),
      add_upsample_command(app, g), add_simulate_command(app, g), add_process_command(app, g),
      add_sweep_command(app, g),    add_render_command(app, g),   add_grid_command(app, g),
      add_report_command(app, g),   add_mesh_command(app, g)};
  strict_integers(app);
  help_shows_defaults(app);
  // After the commands: a subcommand copies its parent's footer when it is made.
  app.footer(
      "Examples:\n"
      "  slampost info scans/office1.pcd --json\n"
      "  slampost convert map.txt map.ply --binary\n"
      "  slampost generate sample.ply --shape planes --points 20000 --outliers 0.05\n"
      "  slampost filter statistical sample.ply clean.ply --k 50 --std 1.0\n"
      "  slampost upsample clean.ply dense.ply --method voxel-grid-dilation --search-radius 3x "
      "--voxel-size 0.5x --iterations 1\n"
      "  slampost align --est KeyFrameTrajectory.txt --gt groundtruth.txt --map MapPoints.txt -o "
      "map_gt.ply\n"
      "Exit codes: 0 success, 1 bad input or processing error, 2 usage error.");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  // SLAMPOST_CHECK_ARGS=1: stop after the command line parsed (every subcommand, option, choice
  // and range checked), before any file is read: tests/docs_commands_test.py runs the docs'
  // commands so.
  if (const char* e = std::getenv("SLAMPOST_CHECK_ARGS"); e && std::string(e) == "1") return 0;

  std::string running = "slampost";
  for (const Command& c : commands)
    if (*c.app) running += " " + c.app->get_name();
  const char* const memory_hint =
      " (lower the input size, --max-points or the sweep's combinations)\n";
  try {
    for (const Command& c : commands)
      if (*c.app) return c.run();
  } catch (const OutOfMemory& e) {
    std::cerr << "slampost: error: "
              << (e.context().empty() ? OutOfMemory(e.bytes(), "running `" + running + "`").what()
                                      : e.what())
              << memory_hint;
    return 1;
  } catch (const ParameterError& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 2;
  } catch (const Error& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "slampost: error: " << OutOfMemory(0, "running `" + running + "`").what()
              << memory_hint;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 1;
  }
  return 2;
}
