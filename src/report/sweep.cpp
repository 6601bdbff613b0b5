// The sweep report: every combination's mean over the datasets, with the sweep's summary.
#include <algorithm>
#include <map>

#include "page.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/report/report.hpp"

namespace slampost::report {

namespace {
using json = nlohmann::ordered_json;

std::string chain_label(const std::vector<pipeline::RowStage>& chain) {
  std::string s;
  for (const auto& c : chain) {
    if (!s.empty()) s += " + ";
    s += c.method;
    if (c.method != "none" && !c.params.empty() && c.params != "-") s += " (" + c.params + ")";
  }
  return s;
}
}  // namespace

std::string sweep_report_html(const std::vector<pipeline::Row>& table,
                              const nlohmann::ordered_json& summary) {
  for (const char* k : {"objective", "tau", "best", "pareto", "per_dataset", "computations"})
    if (!summary.contains(k))
      throw InputError(std::string("sweep summary: no '") + k + "' (not a sweep's summary.json)");
  const double tau = summary["tau"].get<double>();
  // One entry per combination of slot choices (the same across datasets), in combination order:
  // combination c of dataset d is c = d * P + p, as the sweep's summary groups them.
  std::size_t datasets = 0;
  {
    std::vector<std::string> seen;
    for (const pipeline::Row& r : table)
      if (std::find(seen.begin(), seen.end(), r.dataset) == seen.end()) seen.push_back(r.dataset);
    datasets = seen.size();
  }
  const std::size_t P = datasets ? (table.size() + datasets - 1) / datasets : 1;
  struct Agg {
    std::size_t first = 0, n = 0;
    std::string label;
    double points = 0, dev = 0, fs = 0, ch = 0;
  };
  std::map<std::size_t, Agg> by_choice;
  for (const pipeline::Row& r : table) {
    if (!r.evaluated) continue;
    auto [it, fresh] = by_choice.try_emplace(r.combination % P);
    if (fresh) {
      it->second.first = r.combination;
      it->second.label = chain_label(r.chain);
    }
    Agg& a = it->second;
    ++a.n;
    a.points += static_cast<double>(r.points);
    a.dev += r.deviation_pct;
    a.ch += r.chamfer;
    // The F-score at the summary's tau (the objective's), else the first.
    double f = r.per_tau.empty() ? 0.0 : r.per_tau[0].fscore;
    for (const auto& t : r.per_tau)
      if (t.tau == tau) f = t.fscore;
    a.fs += f;
  }
  json c = {{"label", json::array()},  {"combination", json::array()},
            {"points", json::array()}, {"deviation_pct", json::array()},
            {"fscore", json::array()}, {"chamfer", json::array()}};
  for (const auto& [p, a] : by_choice) {
    const double n = static_cast<double>(a.n);
    c["label"].push_back(a.label);
    c["combination"].push_back(a.first);
    c["points"].push_back(a.points / n);
    c["deviation_pct"].push_back(a.dev / n);
    c["fscore"].push_back(a.fs / n);
    c["chamfer"].push_back(a.ch / n);
  }
  const json data = {{"kind", "sweep"}, {"summary", summary}, {"combinations", c}};
  return detail::sweep_page(data.dump());
}

bool is_sweep_dir(const std::filesystem::path& dir) {
  return std::filesystem::exists(dir / "results.json") &&
         std::filesystem::exists(dir / "summary.json");
}

std::string sweep_report_html_from_dir(const std::filesystem::path& dir) {
  if (!is_sweep_dir(dir))
    throw InputError(dir.string() + ": no results.json and summary.json (not a sweep's folder)");
  json rows, summary;
  try {
    rows = json::parse(io::read_file(dir / "results.json"));
    summary = json::parse(io::read_file(dir / "summary.json"));
  } catch (const json::exception& e) {
    throw InputError(dir.string() + ": results.json or summary.json is not valid JSON (" +
                     e.what() + ")");
  }
  if (!rows.is_array()) throw InputError((dir / "results.json").string() + ": not a list of rows");
  std::vector<pipeline::Row> table;
  for (const auto& r : rows) table.push_back(pipeline::row_from_json(r.dump()));
  return sweep_report_html(table, summary);
}

}  // namespace slampost::report
