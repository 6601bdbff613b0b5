// slampost sweep: parameter sweeps, resumable and distributable (argument handling and printing
// only; the run, its log and the processes are pipeline::run_distributed, in the sweep area).
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/report/report.hpp"
#include "slampost/sweep/distributed.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::cli {

namespace {

struct SweepArgs {
  std::string config, out, plot;
  bool resume = false, no_report = false;
  std::size_t stop_after = 0;  ///< tests: exit abruptly (code 3) after this many rows
};

/// The --out folder (default: <CONFIG stem>-sweep), checked: a folder, and none of the sweep's
/// outputs would overwrite one of its inputs.
fs::path sweep_output_folder(const SweepArgs& a, const pipeline::SweepConfig& cfg) {
  fs::path out =
      a.out.empty() ? fs::path(fs::path(a.config).stem().string() + "-sweep") : fs::path(a.out);
  std::vector<fs::path> inputs = pipeline::sweep_input_files(cfg);
  inputs.emplace_back(a.config);
  if (fs::exists(out) && !fs::is_directory(out))
    throw ParameterError("--out " + out.string() +
                         ": is a file, expected a folder for the sweep's outputs");
  io::check_output_folder(out,
                          std::vector<std::string>{"rows.jsonl", "results.csv", "results.json",
                                                   "summary.md", "summary.json", "report.html"},
                          inputs);
  return out;
}

struct SweepTexts {
  std::string markdown, json;  ///< summary.md and summary.json
};

/// The final table, in combination order, and the summary (and report.html unless no_report):
/// written atomically.
SweepTexts write_sweep_outputs(const fs::path& out, const pipeline::DistributedResult& run,
                               const pipeline::SweepPlan& plan, const pipeline::SweepConfig& cfg,
                               bool no_report) {
  const std::vector<pipeline::Row>& table = run.table;
  const pipeline::SweepSummary summary = pipeline::summarize(table, plan, run.counts);
  io::write_file_atomic(out / "results.csv", pipeline::rows_csv(table, cfg));
  io::write_file_atomic(out / "results.json", pipeline::rows_json(table));
  SweepTexts s{pipeline::summary_markdown(summary), pipeline::summary_json(summary)};
  io::write_file_atomic(out / "summary.md", s.markdown);
  io::write_file_atomic(out / "summary.json", s.json);
  if (!no_report)
    io::write_file_atomic(out / "report.html",
                          report::sweep_report_html(table, nlohmann::ordered_json::parse(s.json)));
  return s;
}

int run_sweep(const Globals& g, SweepArgs& a) {
  if (!a.plot.empty())
    throw ParameterError("--plot " + a.plot +
                         ": the PNG plot was replaced by report.html in --out (the table, the "
                         "Pareto front and the per-dataset plots; `slampost report DIR` rewrites "
                         "it); drop --plot");
  // Configuration first: every error in it is reported before any work.
  const pipeline::SweepConfig cfg = pipeline::read_sweep_config(a.config);
  const pipeline::SweepPlan plan = pipeline::make_plan(cfg);
  const fs::path out = sweep_output_folder(a, cfg);

  const std::unique_ptr<pipeline::Transport> transport = pipeline::default_transport();
  const bool root = transport->rank() == 0;
  const bool talk = root && !g.quiet;
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path log_path = out / "rows.jsonl";

  std::unique_ptr<ProgressBar> bar;
  std::size_t logged = 0;
  pipeline::DistributedParams dp;
  dp.log = log_path;
  dp.resume = a.resume;
  dp.parallel = Parallel{g.threads};
  dp.on_note = [&](const std::string& s) {
    if (talk) std::cerr << "note: " << s << "\n";
  };
  dp.on_start = [&](std::size_t already) {
    if (talk) {
      std::cerr << "sweep: " << plan.datasets.size() << " dataset(s)";
      for (const auto& slot : cfg.chain)
        std::cerr << " x " << slot.choices.size() << " " << slot.column << " choices";
      std::cerr << " = " << plan.combinations() << " combinations";
      if (already) std::cerr << ", " << already << " already done";
      if (transport->size() > 1) std::cerr << ", " << transport->size() << " processes";
      std::cerr << "\n";
    }
    bar = std::make_unique<ProgressBar>(talk, plan.combinations() - already, /*eta=*/true);
  };
  dp.on_rows = [&](std::size_t n) {
    logged += n;
    bar->add(n);
    if (a.stop_after && logged >= a.stop_after) std::_Exit(3);  // a simulated crash
  };
  dp.on_fatal = [](int rank, const std::string& what) {
    std::cerr << "slampost: error (process " << rank << "): " << what << "\n";
  };
  pipeline::DistributedResult run;
  try {
    run = pipeline::run_distributed(plan, *transport, dp);
  } catch (const ParameterError&) {
    if (root) throw;
    return 2;  // rank 0 reports it
  } catch (const InputError&) {
    if (root) throw;
    return 1;
  }
  if (!root) return 0;
  bar->finish("combinations done");
  const std::size_t already = run.resumed;

  const SweepTexts sum = write_sweep_outputs(out, run, plan, cfg, a.no_report);
  const std::string& md = sum.markdown;
  const std::string& sj = sum.json;

  json j;
  j["command"] = "sweep";
  j["config"] = a.config;
  j["out"] = out.string();
  j["processes"] = transport->size();
  j["combinations"] = plan.combinations();
  j["resumed"] = already;
  j["computed"] = plan.combinations() - already;
  j["summary"] = json::parse(sj);
  j["outputs"] = {{"log", log_path.string()},
                  {"csv", (out / "results.csv").string()},
                  {"json", (out / "results.json").string()},
                  {"summary", (out / "summary.md").string()}};
  if (!a.no_report) j["outputs"]["report"] = (out / "report.html").string();
  j["seconds"] = since(t0);
  char b[256];
  std::snprintf(b, sizeof b, "\n%zu combinations (%zu computed now) in %.1f s; outputs in %s\n",
                plan.combinations(), plan.combinations() - already, since(t0),
                out.string().c_str());
  emit(g, j, "\n" + md + b);
  return 0;
}

}  // namespace

Command add_sweep_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<SweepArgs>();
  CLI::App* c = app.add_subcommand(
      "sweep", "Parameter sweep: every combination of a chain's slot choices, scored and timed");
  c->add_option("CONFIG", a->config, "Sweep YAML (docs/SWEEP.md)")->required();
  c->add_option("--out", a->out, "Output folder (default: <CONFIG stem>-sweep)");
  c->add_flag("--resume", a->resume,
              "Continue an interrupted sweep in --out: rows already in its log are kept");
  c->add_option("--plot", a->plot, "Removed: report.html holds the plots")->group("");
  c->add_flag(
      "--no-report", a->no_report,
      "Do not write report.html (the interactive table, Pareto front and per-dataset plots)");
  c->add_option("--stop-after", a->stop_after,
                "Testing: exit abruptly (code 3) after logging this many rows")
      ->group("");
  c->footer(
      "Writes into --out: rows.jsonl (the resumable log), results.csv, results.json,\n"
      "summary.md and summary.json. Distributed: mpirun -np N slampost sweep CONFIG --out DIR.\n"
      "Examples:\n"
      "  slampost sweep configs/sweep-fr2-desk.yaml --out out/sweep --threads 2\n"
      "  slampost sweep configs/sweep-fr2-desk.yaml --out out/sweep --resume\n"
      "  mpirun -np 2 slampost sweep configs/sweep-segments.yaml --out out/seg");
  add_globals(c, g);

  return Command{c, [a, &g] { return run_sweep(g, *a); }};
}

}  // namespace slampost::cli
