// The sweep's summary: the best combination per stage type and overall (the study's table 1
// layout), the Pareto front of deviation against points, per-dataset figures, the sharing counts.
#include <algorithm>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

#include "common.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

using detail::num;

namespace {
struct Agg {
  std::size_t p = 0, n = 0;  ///< p: the combination within a dataset
  double dev = 0, fs = 0, ch = 0, sec = 0, pts = 0;
  std::size_t ns = 0;  ///< rows with the study's projective deviation
  double study = 0;
};
}  // namespace

SweepSummary summarize(const std::vector<Row>& table, const SweepPlan& plan,
                       const SweepCounts& counts) {
  const SweepConfig& cfg = plan.config;
  const std::size_t P = plan.per_dataset(), n_slots = cfg.chain.size();
  SweepSummary s;
  s.counts = counts;
  s.tau = cfg.evaluate.taus.empty() ? 0 : cfg.evaluate.taus[0];
  s.objective = cfg.objective == Objective::FScore ? "highest mean F-score at tau " + num(s.tau)
                : cfg.objective == Objective::Deviation ? "lowest mean deviation %"
                : cfg.objective == Objective::Chamfer
                    ? "lowest mean Chamfer distance"
                    : "lowest mean study deviation % (projective correspondences)";
  std::vector<Agg> agg(P);
  for (std::size_t p = 0; p < P; ++p) agg[p].p = p;
  for (const Row& r : table) {
    if (!r.evaluated) continue;
    Agg& a = agg[r.combination % P];
    ++a.n;
    a.dev += r.deviation_pct;
    a.fs += r.per_tau.empty() ? 0 : r.per_tau[0].fscore;
    a.ch += r.chamfer;
    a.sec += r.seconds_filter + r.seconds_upsample;
    a.pts += static_cast<double>(r.points);
    if (r.study) ++a.ns, a.study += r.study_deviation_pct[0];
  }
  auto choice = [&](std::size_t p, std::size_t slot) -> const SweepChoice& {
    return cfg.chain[slot].choices[plan.choice_of(p, slot)];
  };
  auto objective = [&](const Agg& a) {
    const double n = static_cast<double>(a.n);
    return cfg.objective == Objective::FScore      ? a.fs / n
           : cfg.objective == Objective::Deviation ? -a.dev / n
           : cfg.objective == Objective::Chamfer   ? -a.ch / n
                                                   : -a.study / static_cast<double>(a.ns);
  };
  auto entry = [&](const std::string& method, const Agg& a) {
    SummaryEntry e;
    e.method = method;
    for (std::size_t i = 0; i < n_slots; ++i)
      e.chain.push_back({choice(a.p, i).method(), choice(a.p, i).label()});
    const double n = static_cast<double>(a.n);
    e.objective = objective(a);
    if (cfg.objective != Objective::FScore) e.objective = -e.objective;
    e.deviation_pct = a.dev / n;
    e.fscore = a.fs / n;
    e.chamfer = a.ch / n;
    e.seconds = a.sec / n;
    e.points = a.pts / n;
    if (a.ns) e.study_deviation_pct = a.study / static_cast<double>(a.ns);
    e.datasets = a.n;
    return e;
  };
  auto best_of = [&](auto pred) -> const Agg* {
    const Agg* b = nullptr;
    for (const Agg& a : agg)
      if (a.n > 0 && (cfg.objective != Objective::StudyDeviation || a.ns == a.n) && pred(a) &&
          (!b || objective(a) > objective(*b)))
        b = &a;
    return b;
  };
  auto none_from = [&](std::size_t p, std::size_t slot) {
    for (std::size_t i = slot; i < n_slots; ++i)
      if (choice(p, i).stage) return false;
    return true;
  };
  // The raw map: every slot none.
  const Agg* raw = best_of([&](const Agg& a) { return none_from(a.p, 0); });
  if (raw) s.best.push_back(entry("raw map", *raw));
  // Per slot and stage type (in the order they first appear): the best combination whose slot
  // chose that type and every later slot none.
  std::set<std::string> named;
  for (std::size_t i = 0; i < n_slots; ++i) {
    std::vector<std::string> types;
    for (const auto& ch : cfg.chain[i].choices)
      if (ch.stage && std::find(types.begin(), types.end(), ch.stage->type) == types.end())
        types.push_back(ch.stage->type);
    for (const auto& t : types) {
      const Agg* b = best_of([&](const Agg& a) {
        const auto& st = choice(a.p, i).stage;
        return st && st->type == t && none_from(a.p, i + 1);
      });
      if (!b) continue;
      std::string name = stage_type(t).role == StageRole::Filter ? t + " filter" : t;
      if (!named.insert(name).second) name += " (slot " + std::to_string(i + 1) + ")";
      s.best.push_back(entry(name, *b));
    }
  }
  const Agg* best = best_of([](const Agg&) { return true; });
  if (best) s.best.push_back(entry("best combination", *best));
  // Pareto front: no other combination has lower-or-equal deviation and more-or-equal points
  // (one strictly).
  std::vector<const Agg*> v;
  for (const Agg& a : agg)
    if (a.n) v.push_back(&a);
  std::stable_sort(v.begin(), v.end(), [](const Agg* a, const Agg* b) {
    const double pa = a->pts / static_cast<double>(a->n), pb = b->pts / static_cast<double>(b->n);
    if (pa != pb) return pa > pb;
    return a->dev / static_cast<double>(a->n) < b->dev / static_cast<double>(b->n);
  });
  double best_dev = std::numeric_limits<double>::infinity();
  for (const Agg* a : v) {
    const double d = a->dev / static_cast<double>(a->n);
    if (d < best_dev) {
      s.pareto.push_back(entry("pareto", *a));
      best_dev = d;
    }
  }
  std::reverse(s.pareto.begin(), s.pareto.end());  // by points, ascending
  if (best && raw) {
    for (std::size_t d = 0; d < plan.datasets.size(); ++d) {
      const Row* r0 = nullptr;
      const Row* rb = nullptr;
      const std::size_t c0 = d * P + raw->p, cb = d * P + best->p;
      for (const Row& r : table) {
        if (r.combination == c0) r0 = &r;
        if (r.combination == cb) rb = &r;
      }
      if (!r0 || !rb || !r0->evaluated || !rb->evaluated) continue;
      SweepSummary::PerDataset p;
      p.dataset = plan.datasets[d].name;
      p.raw_deviation = r0->deviation_pct;
      p.best_deviation = rb->deviation_pct;
      p.raw_fscore = r0->per_tau.empty() ? 0 : r0->per_tau[0].fscore;
      p.best_fscore = rb->per_tau.empty() ? 0 : rb->per_tau[0].fscore;
      p.raw_points = r0->points;
      p.best_points = rb->points;
      s.per_dataset.push_back(p);
    }
  }
  return s;
}

std::string summary_markdown(const SweepSummary& s) {
  std::string t;
  char b[512];
  auto params = [](const SummaryEntry& e) {
    std::string p;
    for (const auto& c : e.chain)
      if (c.method != "none") p += (p.empty() ? "" : " + ") + c.method + " " + c.params;
    return p.empty() ? std::string("-") : p;
  };
  t += "Objective: " + s.objective + ".\n\n";
  const bool study = std::any_of(s.best.begin(), s.best.end(),
                                 [](const SummaryEntry& e) { return e.study_deviation_pct >= 0; });
  t += "| algorithm | parameters | deviation % | time s | map points | F-score@" + num(s.tau) +
       (study ? " | study deviation % |\n" : " |\n");
  t += study ? "|---|---|---|---|---|---|---|\n" : "|---|---|---|---|---|---|\n";
  for (const auto& e : s.best) {
    std::snprintf(b, sizeof b, "| %s | %s | %.3f | %.2f | %.0f | %.3f |", e.method.c_str(),
                  params(e).c_str(), e.deviation_pct, e.seconds, e.points, e.fscore);
    t += b;
    if (study) {
      std::snprintf(b, sizeof b, " %.3f |", e.study_deviation_pct);
      t += e.study_deviation_pct >= 0 ? std::string(b) : std::string(" - |");
    }
    t += "\n";
  }
  t += "\nPareto front (deviation % vs map points):\n\n| map points | deviation % | F-score | "
       "parameters |\n|---|---|---|---|\n";
  for (const auto& e : s.pareto) {
    std::snprintf(b, sizeof b, "| %.0f | %.3f | %.3f | %s |\n", e.points, e.deviation_pct, e.fscore,
                  params(e).c_str());
    t += b;
  }
  if (s.per_dataset.size() > 1) {
    t += "\nPer dataset, raw map vs the best combination:\n\n| dataset | points raw -> processed | "
         "deviation % raw -> processed | F-score raw -> processed |\n|---|---|---|---|\n";
    for (const auto& p : s.per_dataset) {
      std::snprintf(b, sizeof b, "| %s | %zu -> %zu | %.3f -> %.3f | %.3f -> %.3f |\n",
                    p.dataset.c_str(), p.raw_points, p.best_points, p.raw_deviation,
                    p.best_deviation, p.raw_fscore, p.best_fscore);
      t += b;
    }
  }
  const auto& c = s.counts;
  std::snprintf(b, sizeof b,
                "\nComputations (this run): %zu combinations; filters: %zu settings -> %zu k-NN "
                "passes + %zu radius passes, %zu distinct kept sets; upsampling: %zu runs (naive "
                "%zu); evaluations: %zu (naive %zu).\n",
                c.combinations, c.filter_settings, c.knn_passes, c.radius_passes,
                c.distinct_filter_sets, c.upsample_runs, c.upsample_naive, c.evaluations,
                c.evaluation_naive);
  t += b;
  return t;
}

std::string summary_json(const SweepSummary& s) {
  nlohmann::ordered_json j;
  j["objective"] = s.objective;
  j["tau"] = s.tau;
  auto e = [](const SummaryEntry& x) {
    nlohmann::ordered_json chain = nlohmann::ordered_json::array();
    for (const auto& c : x.chain) chain.push_back({{"method", c.method}, {"params", c.params}});
    nlohmann::ordered_json o{{"method", x.method},       {"chain", chain},
                             {"objective", x.objective}, {"deviation_pct", x.deviation_pct},
                             {"fscore", x.fscore},       {"chamfer", x.chamfer},
                             {"seconds", x.seconds},     {"points", x.points},
                             {"datasets", x.datasets}};
    if (x.study_deviation_pct >= 0) o["study_deviation_pct"] = x.study_deviation_pct;
    return o;
  };
  j["best"] = nlohmann::ordered_json::array();
  for (const auto& x : s.best) j["best"].push_back(e(x));
  j["pareto"] = nlohmann::ordered_json::array();
  for (const auto& x : s.pareto) j["pareto"].push_back(e(x));
  j["per_dataset"] = nlohmann::ordered_json::array();
  for (const auto& p : s.per_dataset)
    j["per_dataset"].push_back({{"dataset", p.dataset},
                                {"raw_points", p.raw_points},
                                {"best_points", p.best_points},
                                {"raw_deviation_pct", p.raw_deviation},
                                {"best_deviation_pct", p.best_deviation},
                                {"raw_fscore", p.raw_fscore},
                                {"best_fscore", p.best_fscore}});
  const auto& c = s.counts;
  j["computations"] = {{"combinations", c.combinations},
                       {"filter_settings", c.filter_settings},
                       {"knn_passes", c.knn_passes},
                       {"radius_passes", c.radius_passes},
                       {"distinct_filter_sets", c.distinct_filter_sets},
                       {"upsample_runs", c.upsample_runs},
                       {"upsample_naive", c.upsample_naive},
                       {"evaluations", c.evaluations},
                       {"evaluation_naive", c.evaluation_naive},
                       {"seconds_prepare", c.seconds_prepare},
                       {"seconds_filter", c.seconds_filter},
                       {"seconds_upsample", c.seconds_upsample},
                       {"seconds_eval", c.seconds_eval}};
  return j.dump(2) + "\n";
}

}  // namespace slampost::pipeline
