// Running a sweep plan over the processes of a Transport (distributed.hpp): the row log on
// rank 0, the done set broadcast, units assigned, rows gathered, the final table.
#include "slampost/sweep/distributed.hpp"

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string_view>

#include "slampost/core/error.hpp"

namespace slampost::pipeline {

namespace {

class LocalTransport final : public Transport {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void broadcast(std::string&) override {}
  void send(int, const std::string&) override {}
  bool poll(Message&) override { return false; }
  void receive(Message&) override {
    throw ParameterError("local transport: no other process sends messages");
  }
  void finalize() override {}
  [[noreturn]] void abort(int code) override { std::exit(code); }
};

/// Rank 0 opens (or resumes) the log; every rank learns the outcome. Throws on every rank.
std::unique_ptr<RowLog> open_log(const SweepPlan& plan, Transport& t, const DistributedParams& p) {
  std::unique_ptr<RowLog> log;
  std::string status;
  if (t.rank() == 0) {
    try {
      if (p.log.has_parent_path()) std::filesystem::create_directories(p.log.parent_path());
      log = std::make_unique<RowLog>(p.log, config_fingerprint(plan.config), p.resume, &plan);
    } catch (const std::exception& e) {
      // The first byte keeps the kind of error across processes: bad input or bad usage.
      status = (dynamic_cast<const InputError*>(&e) ? "I" : "P") + std::string(e.what());
    }
  }
  t.broadcast(status);
  if (!status.empty()) {
    t.finalize();
    if (status[0] == 'I') throw InputError(status.substr(1));
    throw ParameterError(status.substr(1));
  }
  return log;
}

/// The combinations already in the log, known to every rank.
std::vector<char> done_set(const SweepPlan& plan, Transport& t, const std::vector<Row>& rows) {
  std::string text;
  if (t.rank() == 0)
    for (const auto& r : rows) text += std::to_string(r.combination) + "\n";
  t.broadcast(text);
  std::vector<char> done(plan.combinations(), 0);
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t e = text.find('\n', pos);
    const std::size_t c = std::stoull(text.substr(pos, e - pos));
    if (c < done.size()) done[c] = 1;
    pos = e + 1;
  }
  return done;
}

std::vector<Row> rows_of(std::string_view text) {
  std::vector<Row> batch;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t e = text.find('\n', pos);
    batch.push_back(row_from_json(text.substr(pos, e - pos)));
    pos = e + 1;
  }
  return batch;
}

}  // namespace

std::unique_ptr<Transport> local_transport() {
  return std::make_unique<LocalTransport>();
}

#ifndef SLAMPOST_WITH_MPI
std::unique_ptr<Transport> default_transport() {
  return local_transport();
}
#endif

std::string counts_to_json(const SweepCounts& c) {
  nlohmann::json j = nlohmann::json::object();
  SweepCounts::for_each_member([&](const char* name, auto m) { j[name] = c.*m; });
  return j.dump();
}

SweepCounts counts_from_json(const std::string& s) {
  SweepCounts c;
  try {
    const auto j = nlohmann::json::parse(s);
    SweepCounts::for_each_member([&](const char* name, auto m) { j.at(name).get_to(c.*m); });
  } catch (const std::exception& e) {
    throw InputError(std::string("not a sweep counts message: ") + e.what());
  }
  return c;
}

DistributedResult run_distributed(const SweepPlan& plan, Transport& t, const DistributedParams& p) {
  const bool root = t.rank() == 0;
  const std::unique_ptr<RowLog> log = open_log(plan, t, p);
  DistributedResult out;
  out.root = root;
  std::vector<Row> rows = root ? log->existing() : std::vector<Row>{};
  if (root && log->dropped_partial_bytes() && p.on_note)
    p.on_note(p.log.string() + ": dropped a partial last line (" +
              std::to_string(log->dropped_partial_bytes()) + " bytes) of the interrupted run");
  const std::vector<char> done = done_set(plan, t, rows);
  for (char d : done) out.resumed += d != 0;
  if (root && p.on_start) p.on_start(out.resumed);

  const auto units = work_units(plan, t.size());
  const auto assignment = assign_units(units, t.size());
  auto store = [&](std::vector<Row>&& batch) {
    log->append(batch);
    const std::size_t n = batch.size();
    for (auto& r : batch) rows.push_back(std::move(r));
    if (p.on_rows) p.on_rows(n);
  };
  int finished = 0;
  auto drain = [&](bool block) {
    Transport::Message m;
    while (block ? (t.receive(m), true) : t.poll(m)) {
      if (m.tag == Transport::kRows) {
        store(rows_of(m.data));
      } else if (m.tag == Transport::kDone) {
        out.counts += counts_from_json(m.data);
        ++finished;
      }
      if (block) return;
    }
  };
  SweepRunner runner(plan, p.parallel);
  const auto skip = [&](std::size_t c) { return done[c] != 0; };
  try {
    for (std::size_t ui : assignment[static_cast<std::size_t>(t.rank())]) {
      runner.run_unit(units[ui], skip, [&](std::vector<Row>&& batch) {
        if (root) {
          store(std::move(batch));
          drain(false);
        } else {
          std::string s;
          for (const auto& r : batch) s += row_to_json(r) + "\n";
          t.send(Transport::kRows, s);
        }
      });
      if (root) drain(false);
    }
    out.counts += runner.counts();
    if (!root) {
      t.send(Transport::kDone, counts_to_json(runner.counts()));
      t.finalize();
      return out;
    }
    while (finished < t.size() - 1) drain(true);
  } catch (const std::exception& e) {
    if (t.size() == 1) throw;
    // One process failed: the others would wait for it forever.
    if (p.on_fatal) p.on_fatal(t.rank(), e.what());
    t.abort(1);
  }
  t.finalize();
  out.table = final_table(std::move(rows), plan.combinations());
  if (out.table.size() != plan.combinations())
    throw InputError("sweep: " + std::to_string(out.table.size()) + " of " +
                     std::to_string(plan.combinations()) + " combinations in " + p.log.string() +
                     " after the run");
  return out;
}

}  // namespace slampost::pipeline
