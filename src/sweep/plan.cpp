// The sweep's plan: the datasets, the combinations in table order, and the units of work
// balanced over processes.
#include <algorithm>
#include <numeric>
#include <set>

#include "slampost/core/error.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

std::size_t SweepPlan::per_dataset() const {
  std::size_t n = 1;
  for (const auto& s : config.chain) n *= s.choices.size();
  return n;
}

std::size_t SweepPlan::choice_of(std::size_t c, std::size_t slot) const {
  std::size_t stride = 1;
  for (std::size_t i = slot + 1; i < config.chain.size(); ++i)
    stride *= config.chain[i].choices.size();
  return (c / stride) % config.chain.at(slot).choices.size();
}

std::string SweepPlan::id(std::size_t c) const {
  std::string s = datasets[dataset_of(c)].name;
  for (std::size_t i = 0; i < config.chain.size(); ++i) {
    const SweepChoice& ch = config.chain[i].choices[choice_of(c, i)];
    s += '|';
    s += ch.method();
    s += '(';
    s += ch.label();
    s += ')';
  }
  return s;
}

SweepPlan make_plan(const SweepConfig& config) {
  SweepPlan p;
  p.config = config;
  for (const auto& d : p.config.datasets) {
    if (d.preset.empty()) {
      p.datasets.push_back({d.map, &d, 0});
    } else {
      for (auto s : d.segments)
        p.datasets.push_back({d.preset + (d.obstacles ? "+obstacles" : "") + "/seed" +
                                  std::to_string(d.seed) + "/seg" + std::to_string(s),
                              &d, s});
    }
  }
  std::set<std::string> names;
  for (const auto& d : p.datasets)
    if (!names.insert(d.name).second)
      throw ParameterError(config.source + ": dataset '" + d.name + "' is listed twice");
  return p;
}

namespace {
/// Rough relative cost of one choice (an upsampler's output size drives upsampling and
/// evaluation: StageType::cost; a filter or none costs about one evaluation).
double choice_cost(const SweepChoice& ch) {
  if (!ch.stage || ch.stage->role() != StageRole::Upsampler) return 1.0;
  const Stage& s = *ch.stage;
  if (const auto cost = s.spec().cost) return cost(s);
  return 2.0;
}
}  // namespace

std::vector<WorkUnit> work_units(const SweepPlan& plan, int processes) {
  std::vector<WorkUnit> units;
  const std::size_t D = plan.datasets.size();
  const bool per_dataset = D >= 4 * static_cast<std::size_t>(std::max(processes, 1));
  const std::vector<SweepChoice> none(1);
  const std::vector<SweepChoice>& last =
      plan.config.chain.empty() ? none : plan.config.chain.back().choices;
  const bool slots = !plan.config.chain.empty();
  for (std::size_t d = 0; d < D; ++d) {
    if (per_dataset || !slots) {
      WorkUnit w;
      w.dataset = d;
      w.cost = 50.0;  // preparing the dataset
      for (std::size_t u = 0; u < last.size(); ++u) {
        if (slots) w.last.push_back(u);
        w.cost += choice_cost(last[u]);
      }
      units.push_back(std::move(w));
    } else {
      for (std::size_t u = 0; u < last.size(); ++u) units.push_back({d, {u}, choice_cost(last[u])});
    }
  }
  return units;
}

std::vector<std::vector<std::size_t>> assign_units(const std::vector<WorkUnit>& units,
                                                   int processes) {
  const std::size_t P = static_cast<std::size_t>(std::max(processes, 1));
  std::vector<std::size_t> order(units.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return units[a].cost > units[b].cost; });
  std::vector<double> load(P, 0.0);
  std::vector<std::vector<std::size_t>> out(P);
  for (std::size_t i : order) {
    const std::size_t p =
        static_cast<std::size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    load[p] += units[i].cost;
    out[p].push_back(i);
  }
  for (auto& v : out) std::sort(v.begin(), v.end());
  return out;
}

}  // namespace slampost::pipeline
