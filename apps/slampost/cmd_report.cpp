// slampost report: the HTML report of a `process` output folder, made again (argument handling
// and printing only).
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/report/report.hpp"

namespace slampost::cli {

namespace {

struct ReportArgs {
  std::string dir, output;
  std::size_t max_points = report::ReportParams{}.max_viewer_points;
};

int run_report(const Globals& g, const ReportArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path dir(a.dir);
  const fs::path out = a.output.empty() ? dir / "report.html" : fs::path(a.output);
  io::check_outputs(std::vector<fs::path>{out}, report::report_inputs(dir));
  report::ReportParams p;
  p.max_viewer_points = a.max_points;
  p.parallel = Parallel{g.threads};
  report::ProcessReportData d;
  std::string html;
  if (report::is_sweep_dir(dir)) {
    html = report::sweep_report_html_from_dir(dir);
  } else {
    d = [&] {
      const QuietStderr quiet;  // liboctomap reads map.bt for a ground robot's grid
      return report::report_data_from_dir(dir, p.parallel);
    }();
    html = report::process_report_html(d, p);
  }
  io::write_file_atomic(out, html);
  json j = {
      {"report", out.string()}, {"bytes", html.size()}, {"notes", d.notes}, {"seconds", since(t0)}};
  std::string t = out.string() + " (" + std::to_string(html.size() / 1024) + " KiB, " +
                  std::to_string(since(t0)).substr(0, 4) + " s)\n";
  for (const auto& n : d.notes) t += "note: " + n + "\n";
  emit(g, j, t);
  return 0;
}

}  // namespace

Command add_report_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* c = app.add_subcommand(
      "report", "The HTML report of a `process` or `sweep` output folder, made again");
  c->add_option("dir", a->dir, "The output folder of `slampost process` or `slampost sweep`")
      ->required();
  c->add_option("-o,--output", a->output, "The page to write (default DIR/report.html)");
  c->add_option("--max-points", a->max_points,
                "The 3D viewer's clouds together hold at most this many points (thinned evenly)")
      ->check(CLI::Range(1, 100000000));
  c->footer(
      "A process folder: reads summary.json, map.ply, removed.ply and map.bt, and the input map, "
      "trajectory and reference that the summary names (each left out, with a note, when it is "
      "gone). A sweep folder (results.json): reads results.json and summary.json.\n"
      "Example:\n  slampost report result  # writes result/report.html");
  add_globals(c, g);
  return Command{c, [a, &g] { return run_report(g, *a); }};
}

}  // namespace slampost::cli
