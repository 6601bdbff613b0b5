// Running a sweep's units: a depth-first walk over the chain's slots, with the caches that let
// combinations share work (docs/SWEEP.md, "Shared computation").
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <set>
#include <tuple>
#include <unordered_map>

#include "common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/labels.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/sim/simulator.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

using detail::Clock;
using detail::since;

PreparedDataset prepare_dataset(const SweepPlan& plan, std::size_t dataset, const Parallel& par) {
  const auto t0 = Clock::now();
  const DatasetInstance& di = plan.datasets.at(dataset);
  const DatasetSpec& spec = *di.spec;
  Inputs in;
  if (!spec.preset.empty()) {
    sim::SimParams p = sim::preset(spec.preset);
    p.seed = spec.seed;
    p.segment = di.segment;
    p.obstacles = spec.obstacles;
    sim::SimResult r = sim::simulate(p, par);
    in.camera = r.params.camera;
    in.map = std::move(r.map);
    in.keyframes = std::move(r.keyframes);
    in.groundtruth = std::move(r.groundtruth);
    TriangleMesh ref;
    ref.vertices = std::move(r.reference);
    in.reference = std::move(ref);
  } else {
    const io::ReadOptions ro{io::CloudFormat::Auto, par};
    // A sparse model (COLMAP, stella_vslam) as the map brings its keyframes: they serve without
    // `keyframes`, and `keyframes` may name the model too (the ground truth needs it named).
    const auto keyframes_of = [](const std::filesystem::path& p) {
      return io::is_sparse_model(p) ? io::read_sparse_model(p).keyframes
                                    : io::read_trajectory(p).trajectory;
    };
    const std::filesystem::path map = spec.path_of(spec.map);
    io::MapData m = io::read_map(map, ro);
    in.map = std::move(m.cloud);
    if (spec.keyframes.empty() && m.keyframes) in.keyframes = std::move(*m.keyframes);
    if (!spec.keyframes.empty()) in.keyframes = keyframes_of(spec.path_of(spec.keyframes));
    if (!spec.groundtruth.empty())
      in.groundtruth = io::read_trajectory(spec.path_of(spec.groundtruth)).trajectory;
    if (!spec.reference.empty())
      in.reference = io::read_mesh(spec.path_of(spec.reference), ro).mesh;
    if (!spec.camera.empty()) in.camera = read_camera(spec.path_of(spec.camera));
  }
  const EvaluateStage& ev = plan.config.evaluate;
  if ((ev.projective == ProjectiveMode::On || plan.config.objective == Objective::StudyDeviation) &&
      (!in.camera || !in.reference || in.keyframes.empty()))
    throw ParameterError(spec.where + ": dataset " + di.name +
                         ": the study's projective deviation needs a camera (datasets.camera), the "
                         "keyframes and a reference");
  PreparedDataset out;
  out.name = di.name;
  // The pipeline's alignment (no stages, no evaluation, no OctoMap).
  Config c;
  c.chain.clear();
  c.align = plan.config.align;
  c.octomap.enabled = false;
  std::optional<TriangleMesh> ref = std::move(in.reference);
  in.reference.reset();
  Result r = run(in, c, par);
  out.map = std::move(r.map);
  out.keyframes = std::move(r.keyframes);
  out.reference = std::move(ref);
  if (ev.projective != ProjectiveMode::Off) out.camera = in.camera;
  out.labelled_outliers = r.labelled_outliers;
  out.seconds = since(t0);
  return out;
}

SweepCounts& SweepCounts::operator+=(const SweepCounts& o) {
  for_each_member([&](const char*, auto m) { this->*m += o.*m; });
  return *this;
}

namespace {

struct EvalSummary {
  bool evaluated = false;
  double deviation_pct = 0, accuracy_mean = 0, completeness_mean = 0, chamfer = 0;
  std::vector<metrics::TauScores> per_tau;
  bool study = false;
  std::array<double, 4> study_deviation_pct{};  ///< |D|, Dx, Dy, Dz
  double study_matched_share = 0;
  double seconds = 0;
};

/// A subset of the dataset's map (what any chain of filters from the map leaves).
struct SubsetNode {
  std::vector<std::uint32_t> idx;  ///< into the prepared map, ascending
  double spacing = 0;              ///< median spacing, 0 until a relative length needed it
  std::size_t labelled_removed = 0;
};

/// What one filter choice of a slot did to a subset node.
struct Applied {
  std::size_t node = 0;
  double seconds = 0;               ///< the shared pass and the choice's own work
  std::optional<double> clearance;  ///< a trajectory clearance to apply again after upsamplers
};

/// What a combination prefix leaves: a subset node, or (after an upsampler) a cloud.
struct State {
  static constexpr std::size_t kCloud = SIZE_MAX;
  std::size_t node = 0;
  std::shared_ptr<const PointCloud> cloud;  ///< when node == kCloud
  std::vector<double> clearances;           ///< resolved, applied again after every upsampler
  bool upsampled = false;
  std::size_t filtered_points = 0, labelled_removed = 0;  ///< fixed by the first upsampler
};

/// What the slots from some slot on did for one combination of their choices.
struct Outcome {
  bool done = false;
  bool upsampled = false;
  std::size_t filtered_points = 0, points = 0, labelled_removed = 0;
  double sec_filter = 0, sec_upsample = 0;
  EvalSummary eval;
};

}  // namespace

struct SweepRunner::DatasetState {
  std::size_t dataset = SIZE_MAX;
  PreparedDataset data;
  std::size_t labelled = 0;
  std::vector<SubsetNode> nodes;  ///< node 0: the whole map
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> by_hash;
  std::map<std::pair<std::size_t, std::size_t>, std::vector<Applied>> expansions;  ///< (node, slot)
  std::map<std::pair<std::uint64_t, std::size_t>, EvalSummary> evals;  ///< by output cloud
  std::optional<metrics::Reference> reference;  ///< the reference's search structure, once
  /// The reference's depth images for the study's projective deviation, once (with a camera).
  std::optional<metrics::ProjectiveReference> projective;
};

/// One unit's walk over the chain.
struct SweepRunner::UnitRun {
  SweepRunner& R;
  DatasetState& S;
  const WorkUnit& unit;
  const std::function<bool(std::size_t)>& skip;
  const std::function<void(std::vector<Row>&&)>& on_rows;
  const std::vector<SweepSlot>& chain;
  std::vector<std::size_t> span;  ///< span[s]: combinations below a prefix of s slots
  std::vector<char> in_unit;      ///< per choice of the last slot
  std::vector<Row> buffer;
  std::map<std::tuple<std::size_t, std::size_t, std::vector<double>>, std::vector<Outcome>> memo;

  UnitRun(SweepRunner& r, DatasetState& s, const WorkUnit& u,
          const std::function<bool(std::size_t)>& sk,
          const std::function<void(std::vector<Row>&&)>& on)
      : R(r), S(s), unit(u), skip(sk), on_rows(on), chain(r.plan_.config.chain) {
    span.assign(chain.size() + 1, 1);
    for (std::size_t i = chain.size(); i > 0; --i)
      span[i - 1] = span[i] * chain[i - 1].choices.size();
    if (!chain.empty()) {
      in_unit.assign(chain.back().choices.size(), 0);
      for (std::size_t j : unit.last) in_unit.at(j) = 1;
    }
  }

  std::size_t global(std::size_t local) const { return unit.dataset * span[0] + local; }

  /// Whether a combination below local prefix `base` (of s slots) is in the unit and not done.
  bool needed(std::size_t s, std::size_t base) const {
    for (std::size_t l = base; l < base + span[s]; ++l)
      if ((chain.empty() || in_unit[l % chain.back().choices.size()]) && !skip(global(l)))
        return true;
    return false;
  }

  void flush() {
    if (buffer.empty()) return;
    R.counts_.combinations += buffer.size();
    on_rows(std::move(buffer));
    buffer.clear();
  }

  void emit(std::size_t local, const Outcome& o, double pre_f, double pre_u) {
    const std::size_t c = global(local);
    if (skip(c)) return;
    Row r;
    r.combination = c;
    r.id = R.plan_.id(c);
    r.dataset = S.data.name;
    for (std::size_t i = 0; i < chain.size(); ++i) {
      const SweepChoice& ch = chain[i].choices[R.plan_.choice_of(c, i)];
      r.chain.push_back({ch.method(), ch.label()});
    }
    r.input_points = S.data.map.size();
    r.filtered_points = o.filtered_points;
    r.points = o.points;
    r.evaluated = o.eval.evaluated;
    r.deviation_pct = o.eval.deviation_pct;
    r.accuracy_mean = o.eval.accuracy_mean;
    r.completeness_mean = o.eval.completeness_mean;
    r.chamfer = o.eval.chamfer;
    r.per_tau = o.eval.per_tau;
    r.study = o.eval.study;
    r.study_deviation_pct = o.eval.study_deviation_pct;
    r.study_matched_share = o.eval.study_matched_share;
    r.removed_labelled_outliers = o.labelled_removed;
    r.seconds_filter = pre_f + o.sec_filter;
    r.seconds_upsample = pre_u + o.sec_upsample;
    r.seconds_eval = o.eval.seconds;
    ++R.counts_.evaluation_naive;
    if (o.upsampled) ++R.counts_.upsample_naive;
    buffer.push_back(std::move(r));
  }

  EvalSummary evaluate(const PointCloud& out) {
    const SweepConfig& cfg = R.plan_.config;
    if (!S.data.reference || out.empty()) return {};
    const auto key = std::make_pair(cloud_hash(out), out.size());
    if (auto it = S.evals.find(key); it != S.evals.end()) return it->second;
    flush();
    const auto te = Clock::now();
    metrics::EvalParams ep;
    ep.taus = cfg.evaluate.taus;
    ep.crop = cfg.evaluate.crop;
    ep.crop_margin = cfg.evaluate.crop_margin;
    ep.parallel = R.par_;
    if (!S.reference) S.reference.emplace(*S.data.reference, ep);
    const metrics::EvalResult e = metrics::evaluate(out, *S.reference, ep);
    EvalSummary s;
    s.evaluated = true;
    s.deviation_pct = e.deviation_pct;
    s.accuracy_mean = e.accuracy_mean;
    s.completeness_mean = e.completeness_mean;
    s.chamfer = e.chamfer;
    s.per_tau = e.per_tau;
    if (S.data.camera && !S.data.keyframes.empty()) {
      if (!S.projective)
        S.projective.emplace(projective_reference(*S.data.reference, S.data.keyframes,
                                                  *S.data.camera, cfg.evaluate, R.par_,
                                                  /*medians=*/false));
      const metrics::ProjectiveResult p =
          metrics::evaluate_projective(out, *S.projective, e.reference_diagonal);
      s.study = true;
      s.study_deviation_pct = {p.deviation_pct[3], p.deviation_pct[0], p.deviation_pct[1],
                               p.deviation_pct[2]};
      s.study_matched_share = p.matched_share;
    }
    s.seconds = since(te);
    ++R.counts_.evaluations;
    R.counts_.seconds_eval += s.seconds;
    S.evals.emplace(key, s);
    return s;
  }

  /// The subset node holding `kept` (indices into node `parent`'s points), created when new.
  std::size_t intern(std::size_t parent, const std::vector<std::uint32_t>& kept) {
    std::vector<std::uint32_t> idx(kept.size());
    const auto& p = S.nodes[parent].idx;
    for (std::size_t i = 0; i < kept.size(); ++i) idx[i] = p[kept[i]];
    const std::uint64_t h = index_set_hash(idx);
    for (std::size_t cand : S.by_hash[h])
      if (S.nodes[cand].idx == idx) return cand;
    SubsetNode n;
    n.labelled_removed = S.labelled - filters::count_labelled(S.data.map, idx);
    n.idx = std::move(idx);
    S.by_hash[h].push_back(S.nodes.size());
    S.nodes.push_back(std::move(n));
    return S.nodes.size() - 1;
  }

  /// Every filter choice of slot s applied to subset node `node` (cached per dataset). The
  /// statistical filters share one k-NN pass per k, the radius filters one radius pass.
  const std::vector<Applied>& expansion(std::size_t node, std::size_t s) {
    const auto key = std::make_pair(node, s);
    if (auto it = S.expansions.find(key); it != S.expansions.end()) return it->second;
    const auto tf = Clock::now();
    const SweepSlot& slot = chain[s];
    const PointCloud cloud = S.data.map.select(S.nodes[node].idx);
    LengthBase base(cloud, R.par_);
    const StageContext ctx{&S.data.keyframes, R.par_};
    std::map<int, StatisticalSweep> stat;
    std::optional<RadiusSweep> rad;
    double rmax = 0;
    int bmax = 0;
    std::vector<double> radius_of(slot.choices.size(), 0.0);
    for (std::size_t j = 0; j < slot.choices.size(); ++j) {
      const auto& st = slot.choices[j].stage;
      if (st && shared_pass(*st) == SharedPass::Radius) {
        radius_of[j] = base.resolve(st->length("radius"), "radius.radius");
        rmax = std::max(rmax, radius_of[j]);
        bmax = std::max(bmax, st->integer("min_neighbors"));
      }
    }
    if (rmax > 0) {
      RadiusSweepParams rp;
      rp.max_radius = rmax;
      rp.max_neighbors = bmax;
      rp.parallel = R.par_;
      rad = radius_sweep(cloud, rp);
      ++R.counts_.radius_passes;
    }
    std::vector<Applied> out(slot.choices.size());
    std::set<std::size_t> distinct;
    for (std::size_t j = 0; j < slot.choices.size(); ++j) {
      const auto ts = Clock::now();
      const auto& st = slot.choices[j].stage;
      if (st && st->role() == StageRole::Upsampler) continue;
      ++R.counts_.filter_settings;
      Applied& a = out[j];
      if (!st) {
        a.node = node;
        distinct.insert(node);
        continue;
      }
      std::vector<std::uint32_t> kept;
      double shared = 0;
      if (shared_pass(*st) == SharedPass::Statistical) {
        const int k = st->integer("k");
        if (!stat.count(k)) {
          StatisticalSweepParams sp;
          sp.k = k;
          sp.parallel = R.par_;
          stat.emplace(k, statistical_sweep(cloud, sp));
          ++R.counts_.knn_passes;
        }
        kept = stat.at(k).kept(st->number("std"));
        shared = stat.at(k).seconds;
      } else if (shared_pass(*st) == SharedPass::Radius) {
        kept = rad->kept(radius_of[j], st->integer("min_neighbors"));
        shared = rad->seconds;
      } else {
        StageResult res = run_stage(*st, cloud, ctx);
        kept = std::move(res.filter.kept);
        if (!res.skipped && repeats_after_upsampling(*st, S.data.keyframes))
          a.clearance = res.parameters.front().second;
      }
      a.node = intern(node, kept);
      distinct.insert(a.node);
      a.seconds = shared + since(ts);
    }
    // (the base may have been computed for the radii: keep it for the upsamplers)
    if (base.used() > 0 && S.nodes[node].spacing == 0) S.nodes[node].spacing = base.used();
    R.counts_.distinct_filter_sets += distinct.size();
    R.counts_.seconds_filter += since(tf);
    return S.expansions.emplace(key, std::move(out)).first->second;
  }

  struct Step {
    State child;
    double f = 0, u = 0;
  };

  Step apply(std::size_t s, std::size_t j, const State& st) {
    const SweepChoice& ch = chain[s].choices[j];
    Step step;
    step.child = st;
    if (!ch.stage) return step;
    const Stage& stage = *ch.stage;
    const StageContext ctx{&S.data.keyframes, R.par_};
    if (stage.role() == StageRole::Filter) {
      if (st.node != State::kCloud) {
        const Applied& a = expansion(st.node, s)[j];
        step.child.node = a.node;
        if (a.clearance) step.child.clearances.push_back(*a.clearance);
        step.f = a.seconds;
      } else {
        StageResult res = run_stage(stage, *st.cloud, ctx);
        step.child.cloud = std::make_shared<const PointCloud>(st.cloud->select(res.filter.kept));
        if (!res.skipped && repeats_after_upsampling(stage, S.data.keyframes))
          step.child.clearances.push_back(res.parameters.front().second);
        step.f = res.seconds;
      }
      return step;
    }
    // An upsampler, then every earlier clearance again (as pipeline::run).
    const bool subset = st.node != State::kCloud;
    const PointCloud input = subset ? S.data.map.select(S.nodes[st.node].idx) : *st.cloud;
    State& c = step.child;
    c.node = State::kCloud;
    if (!st.upsampled) {
      c.upsampled = true;
      c.filtered_points = input.size();
      c.labelled_removed = subset ? S.nodes[st.node].labelled_removed : st.labelled_removed;
    }
    if (input.empty()) {
      c.cloud = std::make_shared<const PointCloud>();
      return step;
    }
    flush();
    const auto tu = Clock::now();
    const double known = subset ? S.nodes[st.node].spacing : 0.0;
    PointCloud out;
    const bool mls = stage.spec().mls;
    if (!mls || stage.flag("free_space") || stage.flag("trim_edges") || stage.flag("keep_input") ||
        stage.text("target_spacing") != "off") {
      // Not a plain MLS run: the stage runner, as pipeline::run (its own spacing base).
      Stage capped = stage;
      if (mls) capped.set("cap", true);  // a sweep thins instead of failing
      out = std::move(run_stage(capped, input, ctx).mls.cloud);
    } else {
      LengthBase base = known > 0 ? LengthBase(known) : LengthBase(input, R.par_);
      upsample::MlsParams p = mls_params(stage, base, R.par_);
      p.output_limit = upsample::OutputLimit::Cap;  // a sweep thins instead of failing
      out = upsample::mls(input, p).cloud;
      if (subset && known == 0 && base.used() > 0) S.nodes[st.node].spacing = base.used();
    }
    for (const double cl : st.clearances) {
      Stage again = make_stage("trajectory-clearance", stage.where);
      again.set("clearance", search::Length{cl, false});
      const StageResult cr = run_stage(again, out, ctx);
      if (!cr.filter.removed.empty()) out = out.select(cr.filter.kept);
    }
    c.cloud = std::make_shared<const PointCloud>(std::move(out));
    step.u = since(tu);
    ++R.counts_.upsample_runs;
    R.counts_.seconds_upsample += step.u;
    return step;
  }

  /// Runs slots s.. on `st` for the combinations below local prefix `base`, emits their rows
  /// (the prefix's seconds pre_f / pre_u added) and returns their outcomes (entries outside the
  /// unit, or skipped, are not done). `complete`: nothing needed was skipped.
  std::vector<Outcome> suffix(std::size_t s, const State& st, std::size_t base, double pre_f,
                              double pre_u, bool& complete) {
    complete = true;
    if (s == chain.size()) {
      Outcome o;
      o.done = true;
      const PointCloud cloud =
          st.node != State::kCloud ? S.data.map.select(S.nodes[st.node].idx) : *st.cloud;
      o.upsampled = st.upsampled;
      o.points = cloud.size();
      o.filtered_points = st.upsampled ? st.filtered_points : cloud.size();
      o.labelled_removed = st.upsampled ? st.labelled_removed : S.nodes[st.node].labelled_removed;
      o.eval = evaluate(cloud);
      emit(base, o, pre_f, pre_u);
      return {o};
    }
    const bool memoable = st.node != State::kCloud;
    const auto key = std::make_tuple(s, st.node, st.clearances);
    if (memoable)
      if (auto it = memo.find(key); it != memo.end()) {
        for (std::size_t k = 0; k < it->second.size(); ++k)
          if (it->second[k].done) emit(base + k, it->second[k], pre_f, pre_u);
        return it->second;
      }
    std::vector<Outcome> out(span[s]);
    const std::size_t stride = span[s + 1];
    for (std::size_t j = 0; j < chain[s].choices.size(); ++j) {
      if (s + 1 == chain.size() && !in_unit[j]) continue;
      const std::size_t b = base + j * stride;
      if (!needed(s + 1, b)) {
        complete = false;
        continue;
      }
      const Step step = apply(s, j, st);
      bool sub_complete = true;
      std::vector<Outcome> sub =
          suffix(s + 1, step.child, b, pre_f + step.f, pre_u + step.u, sub_complete);
      complete = complete && sub_complete;
      for (std::size_t k = 0; k < sub.size(); ++k) {
        Outcome& o = out[j * stride + k];
        o = std::move(sub[k]);
        o.sec_filter += step.f;
        o.sec_upsample += step.u;
      }
    }
    if (memoable && complete) memo.emplace(key, out);
    return out;
  }
};

SweepRunner::SweepRunner(const SweepPlan& plan, const Parallel& parallel)
    : plan_(plan), par_(parallel) {}
SweepRunner::~SweepRunner() = default;

void SweepRunner::run_unit(const WorkUnit& unit, const std::function<bool(std::size_t)>& skip,
                           const std::function<void(std::vector<Row>&&)>& on_rows) {
  if (!state_ || state_->dataset != unit.dataset) {
    // Nothing to do for this unit (resume): the dataset is not even prepared.
    DatasetState probe;
    probe.dataset = unit.dataset;
    if (!UnitRun(*this, probe, unit, skip, on_rows).needed(0, 0)) return;
    state_ = std::make_unique<DatasetState>();
    DatasetState& S = *state_;
    S.dataset = unit.dataset;
    S.data = prepare_dataset(plan_, unit.dataset, par_);
    counts_.seconds_prepare += S.data.seconds;
    S.labelled = filters::count_labelled(S.data.map);
    SubsetNode root;
    root.idx.resize(S.data.map.size());
    std::iota(root.idx.begin(), root.idx.end(), 0u);
    S.by_hash[index_set_hash(root.idx)].push_back(0);
    S.nodes.push_back(std::move(root));
  }
  UnitRun run(*this, *state_, unit, skip, on_rows);
  if (!run.needed(0, 0)) return;
  bool complete = true;
  run.suffix(0, State{}, 0, 0.0, 0.0, complete);
  run.flush();
}

}  // namespace slampost::pipeline
