// slampost sweep: parameter sweeps, resumable and distributable (argument handling, the log,
// message passing and printing only; the computation is pipeline::SweepRunner).
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/pipeline/sweep.hpp"
#include "sweep_dist.hpp"

namespace slampost::cli {

namespace {

struct SweepArgs {
  std::string config, out, plot, title = "deviation per dataset: raw map vs best combination";
  bool resume = false;
  std::size_t stop_after = 0;  ///< tests: exit abruptly (code 3) after this many rows
};

std::string counts_text(const pipeline::SweepCounts& c) {
  nlohmann::json j = {{"combinations", c.combinations},
                      {"knn_passes", c.knn_passes},
                      {"radius_passes", c.radius_passes},
                      {"filter_settings", c.filter_settings},
                      {"distinct_filter_sets", c.distinct_filter_sets},
                      {"upsample_runs", c.upsample_runs},
                      {"upsample_naive", c.upsample_naive},
                      {"evaluations", c.evaluations},
                      {"evaluation_naive", c.evaluation_naive},
                      {"seconds_filter", c.seconds_filter},
                      {"seconds_upsample", c.seconds_upsample},
                      {"seconds_eval", c.seconds_eval},
                      {"seconds_prepare", c.seconds_prepare}};
  return j.dump();
}

pipeline::SweepCounts counts_from(const std::string& s) {
  const auto j = nlohmann::json::parse(s);
  pipeline::SweepCounts c;
  c.combinations = j.at("combinations");
  c.knn_passes = j.at("knn_passes");
  c.radius_passes = j.at("radius_passes");
  c.filter_settings = j.at("filter_settings");
  c.distinct_filter_sets = j.at("distinct_filter_sets");
  c.upsample_runs = j.at("upsample_runs");
  c.upsample_naive = j.at("upsample_naive");
  c.evaluations = j.at("evaluations");
  c.evaluation_naive = j.at("evaluation_naive");
  c.seconds_filter = j.at("seconds_filter");
  c.seconds_upsample = j.at("seconds_upsample");
  c.seconds_eval = j.at("seconds_eval");
  c.seconds_prepare = j.at("seconds_prepare");
  return c;
}

}  // namespace

Command add_sweep_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<SweepArgs>();
  CLI::App* c = app.add_subcommand(
      "sweep", "Parameter sweep: every filter x upsampler combination, scored and timed");
  c->add_option("CONFIG", a->config, "Sweep YAML (docs/SWEEP.md)")->required();
  c->add_option("--out", a->out, "Output folder (default: <CONFIG stem>-sweep)");
  c->add_flag("--resume", a->resume,
              "Continue an interrupted sweep in --out: rows already in its log are kept");
  c->add_option("--plot", a->plot,
                "Also write a PNG of deviation % per dataset, raw map vs the best combination");
  c->add_option("--title", a->title, "Title of the --plot");
  c->add_option("--stop-after", a->stop_after,
                "Testing: exit abruptly (code 3) after logging this many rows")
      ->group("");
  c->footer(
      "Writes into --out: rows.jsonl (the resumable log), results.csv, results.json,\n"
      "summary.md and summary.json. Distributed: mpirun -np N slampost sweep CONFIG --out DIR.\n"
      "Examples:\n"
      "  slampost sweep configs/sweep-fr2-desk.yaml --out out/sweep --threads 2\n"
      "  slampost sweep configs/sweep-fr2-desk.yaml --out out/sweep --resume\n"
      "  mpirun -np 2 slampost sweep configs/sweep-segments.yaml --out out/seg --plot seg.png");
  add_globals(c, g);

  auto run = [a, &g]() -> int {
    // Configuration first: every error in it is reported before any work.
    const pipeline::SweepConfig cfg = pipeline::read_sweep_config(a->config);
    const pipeline::SweepPlan plan = pipeline::make_plan(cfg);
    fs::path out = a->out.empty() ? fs::path(fs::path(a->config).stem().string() + "-sweep")
                                  : fs::path(a->out);
    const std::vector<fs::path> inputs = [&] {
      std::vector<fs::path> v{a->config};
      for (const auto& d : cfg.datasets)
        for (const std::string* s : {&d.map, &d.keyframes, &d.groundtruth, &d.reference})
          if (!s->empty()) v.emplace_back(*s);
      return v;
    }();
    for (const char* name :
         {"rows.jsonl", "results.csv", "results.json", "summary.md", "summary.json"})
      io::ensure_not_input(out / name, inputs);
    if (!a->plot.empty()) io::ensure_not_input(a->plot, inputs);

    const dist::Comm comm = dist::init(nullptr, nullptr);
    const bool root = comm.rank == 0;
    const bool talk = root && !g.quiet;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string fingerprint = pipeline::config_fingerprint(cfg);
    const fs::path log_path = out / "rows.jsonl";

    // Rank 0 opens (or resumes) the log; every rank learns which combinations are done.
    std::unique_ptr<pipeline::RowLog> log;
    std::string status;
    if (root) {
      try {
        fs::create_directories(out);
        log = std::make_unique<pipeline::RowLog>(log_path, fingerprint, a->resume);
      } catch (const std::exception& e) {
        status = e.what();
        if (status.empty()) status = "error";
      }
    }
    dist::broadcast(status);
    if (!status.empty()) {
      dist::finalize();
      if (root) throw ParameterError(status);
      return 2;
    }
    std::vector<pipeline::Row> rows = root ? log->existing() : std::vector<pipeline::Row>{};
    if (root && log->dropped_partial_bytes() && talk)
      std::cerr << "note: " << log_path.string() << ": dropped a partial last line ("
                << log->dropped_partial_bytes() << " bytes) of the interrupted run\n";
    std::string done_text;
    if (root)
      for (const auto& r : rows) done_text += std::to_string(r.combination) + "\n";
    dist::broadcast(done_text);
    std::vector<char> done(plan.combinations(), 0);
    {
      std::size_t pos = 0;
      while (pos < done_text.size()) {
        const std::size_t e = done_text.find('\n', pos);
        const std::size_t cidx = std::stoull(done_text.substr(pos, e - pos));
        if (cidx < done.size()) done[cidx] = 1;
        pos = e + 1;
      }
    }
    std::size_t already = 0;
    for (char d : done) already += d != 0;

    const auto units = pipeline::work_units(plan, comm.size);
    const auto assignment = pipeline::assign_units(units, comm.size);
    if (talk) {
      std::cerr << "sweep: " << plan.datasets.size() << " dataset(s) x " << cfg.filters.size()
                << " filter settings x " << cfg.upsamplers.size()
                << " upsampling settings = " << plan.combinations() << " combinations";
      if (already) std::cerr << ", " << already << " already done";
      if (comm.size > 1) std::cerr << ", " << comm.size << " processes";
      std::cerr << "\n";
    }

    ProgressBar bar(talk, plan.combinations() - already, /*eta=*/true);
    std::size_t logged = 0;
    auto store = [&](std::vector<pipeline::Row>&& batch) {
      log->append(batch);
      logged += batch.size();
      bar.add(batch.size());
      if (a->stop_after && logged >= a->stop_after) std::_Exit(3);  // a simulated crash
      for (auto& r : batch) rows.push_back(std::move(r));
    };
    pipeline::SweepCounts counts;
    int finished_ranks = 0;
    auto drain = [&](bool block) {
      dist::Message m;
      while (block ? (dist::receive(m), true) : dist::poll(m)) {
        if (m.tag == dist::kRows) {
          std::vector<pipeline::Row> batch;
          std::size_t pos = 0;
          while (pos < m.data.size()) {
            const std::size_t e = m.data.find('\n', pos);
            batch.push_back(pipeline::row_from_json(std::string_view(m.data).substr(pos, e - pos)));
            pos = e + 1;
          }
          store(std::move(batch));
        } else if (m.tag == dist::kDone) {
          counts += counts_from(m.data);
          ++finished_ranks;
        }
        if (block) return;
      }
    };

    pipeline::SweepRunner runner(plan, Parallel{g.threads});
    const auto skip = [&](std::size_t cidx) { return done[cidx] != 0; };
    try {
      for (std::size_t ui : assignment[static_cast<std::size_t>(comm.rank)]) {
        runner.run_unit(units[ui], skip, [&](std::vector<pipeline::Row>&& batch) {
          if (root) {
            store(std::move(batch));
            drain(false);
          } else {
            std::string s;
            for (const auto& r : batch) s += pipeline::row_to_json(r) + "\n";
            dist::send(dist::kRows, s);
          }
        });
        if (root) drain(false);
      }
      counts += runner.counts();
      if (!root) {
        dist::send(dist::kDone, counts_text(runner.counts()));
        dist::finalize();
        return 0;
      }
      while (finished_ranks < comm.size - 1) drain(true);
    } catch (const std::exception& e) {
      if (comm.size == 1) throw;
      // One process failed: the others would wait for it forever.
      std::cerr << "slampost: error (process " << comm.rank << "): " << e.what() << "\n";
      dist::abort(1);
    }
    dist::finalize();
    bar.finish("combinations done");

    // The final table, in combination order, and the summary: written atomically.
    const std::vector<pipeline::Row> table =
        pipeline::final_table(std::move(rows), plan.combinations());
    if (table.size() != plan.combinations())
      throw InputError("sweep: " + std::to_string(table.size()) + " of " +
                       std::to_string(plan.combinations()) + " combinations in " +
                       log_path.string() + " after the run");
    const pipeline::SweepSummary summary = pipeline::summarize(table, plan, counts);
    io::write_file_atomic(out / "results.csv", pipeline::rows_csv(table, cfg.evaluate.taus));
    io::write_file_atomic(out / "results.json", pipeline::rows_json(table));
    const std::string md = pipeline::summary_markdown(summary);
    io::write_file_atomic(out / "summary.md", md);
    const std::string sj = pipeline::summary_json(summary);
    io::write_file_atomic(out / "summary.json", sj);
    if (!a->plot.empty()) pipeline::write_deviation_plot(a->plot, summary, a->title);

    json j;
    j["command"] = "sweep";
    j["config"] = a->config;
    j["out"] = out.string();
    j["processes"] = comm.size;
    j["combinations"] = plan.combinations();
    j["resumed"] = already;
    j["computed"] = plan.combinations() - already;
    j["summary"] = json::parse(sj);
    j["outputs"] = {{"log", log_path.string()},
                    {"csv", (out / "results.csv").string()},
                    {"json", (out / "results.json").string()},
                    {"summary", (out / "summary.md").string()}};
    if (!a->plot.empty()) j["outputs"]["plot"] = a->plot;
    j["seconds"] = since(t0);
    char b[256];
    std::snprintf(b, sizeof b, "\n%zu combinations (%zu computed now) in %.1f s; outputs in %s\n",
                  plan.combinations(), plan.combinations() - already, since(t0),
                  out.string().c_str());
    emit(g, j, "\n" + md + b);
    return 0;
  };
  return Command{c, run};
}

}  // namespace slampost::cli
