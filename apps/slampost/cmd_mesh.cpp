// slampost mesh: the surface cut from the map's Delaunay tetrahedra by the keyframes' rays
// (slampost::mesh::ray_cut_mesh; argument handling and printing only).
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/mesh_sampling.hpp"
#include "slampost/io/file.hpp"
#include "slampost/mesh/mesh.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

namespace {

struct MeshArgs {
  std::string in, out, traj, traj_format = "auto", samples;
  std::string merge = "0.1x", behind = "1x", max_edge = "20x", sample_spacing = "1x";
  std::size_t min_component = 20, max_memory_mb = 6144, max_samples = 20000000;
  double quality = 0.1, unseen = 0.05;
};

json counts_json(const mesh::RayMeshCounts& c) {
  return {{"input_points", c.input_points},
          {"merged_points", c.merged_points},
          {"not_vertices", c.not_vertices},
          {"tetrahedra", c.tetrahedra},
          {"hull_facets", c.hull_facets},
          {"rays", c.rays},
          {"rays_lost", c.rays_lost},
          {"rays_from_lists", c.rays_from_lists},
          {"rays_from_attribute", c.rays_from_attribute},
          {"rays_from_nearest", c.rays_from_nearest},
          {"free_cells", c.free_cells},
          {"solid_cells", c.solid_cells},
          {"faces_cut", c.faces_cut},
          {"removed_long", c.removed_long},
          {"removed_small", c.removed_small},
          {"components", c.components}};
}

int run_mesh(const Globals& g, const MeshArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  mesh::RayMeshParams p;
  p.merge_radius = search::parse_length(a.merge, "--merge");
  p.behind = search::parse_length(a.behind, "--behind");
  p.max_edge = search::parse_length(a.max_edge, "--max-edge");
  p.min_component_faces = a.min_component;
  p.quality_weight = a.quality;
  p.unseen_weight = a.unseen;
  p.max_memory_bytes = a.max_memory_mb << 20;
  p.parallel = Parallel{g.threads};
  const search::Length spacing = search::parse_length(a.sample_spacing, "--sample-spacing");
  {
    std::vector<fs::path> ins{a.in};
    if (!a.traj.empty()) ins.push_back(a.traj);
    std::vector<fs::path> outs{a.out};
    if (!a.samples.empty()) outs.push_back(a.samples);
    io::check_outputs(outs, ins);
  }
  io::MapData d = load_map(g, a.in);
  Trajectory kf;
  if (!a.traj.empty()) {
    kf = read_trajectory_arg(a.traj, a.traj_format, "auto", "").trajectory;
  } else if (d.keyframes) {
    kf = std::move(*d.keyframes);
  } else {
    throw ParameterError(
        "--keyframes is required (the keyframes in the map's frame; a COLMAP or "
        "stella_vslam model brings its own)");
  }
  const double t_load = since(t0);
  const mesh::RayMeshResult r = mesh::ray_cut_mesh(d.cloud, {}, kf, p);
  TriangleMesh m;
  m.vertices.positions = r.vertices;
  m.triangles = r.faces;
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.inputs = {a.in};
  if (!a.traj.empty()) wo.inputs.push_back(a.traj);
  const auto t1 = std::chrono::steady_clock::now();
  io::write_mesh(a.out, m, wo);
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  j["keyframes"] = kf.size();
  j["parameters"] = {{"merge_radius", r.merge_radius},
                     {"behind", r.behind},
                     {"max_edge", r.max_edge},
                     {"min_component_faces", a.min_component},
                     {"quality_weight", a.quality},
                     {"unseen_weight", a.unseen},
                     {"max_memory_bytes", p.max_memory_bytes}};
  j["median_spacing"] = r.median_spacing;
  j["counts"] = counts_json(r.counts);
  j["vertices"] = r.vertices.size();
  j["faces"] = r.faces.size();
  if (!a.samples.empty()) {
    PointCloud s;
    s.positions = sample_mesh_surface(m, spacing.resolve(r.median_spacing), a.max_samples);
    wo.inputs.push_back(a.out);
    io::write_cloud(a.samples, s, wo);
    j["samples"] = {
        {"file", a.samples}, {"points", s.size()}, {"spacing", spacing.resolve(r.median_spacing)}};
  }
  const auto& s = r.seconds;
  j["seconds"] = {{"load", t_load},  {"merge", s.merge},   {"delaunay", s.delaunay},
                  {"rays", s.rays},  {"cut", s.cut},       {"extract", s.extract},
                  {"mesh", s.total}, {"write", since(t1)}, {"total", since(t0)}};
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "mesh: %zu points (%zu after merging), %zu tetrahedra, %zu rays (%zu lost) -> "
                "%zu vertices, %zu faces in %zu component(s) (%.3f s)\n",
                r.counts.input_points, r.counts.merged_points, r.counts.tetrahedra, r.counts.rays,
                r.counts.rays_lost, r.vertices.size(), r.faces.size(), r.counts.components,
                s.total);
  emit(g, j, buf);
  return 0;
}

}  // namespace

Command add_mesh_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<MeshArgs>();
  CLI::App* c = app.add_subcommand(
      "mesh", "Surface mesh cut from the map's Delaunay tetrahedra by the keyframes' rays");
  c->add_option("IN", a->in, "Map (cloud with observer lists, or a sparse model)")->required();
  c->add_option("OUT", a->out, "Output mesh (PLY with faces)")->required();
  c->add_option("--keyframes", a->traj,
                "Keyframe trajectory the observer indices refer to (default: a sparse model's "
                "own keyframes)");
  c->add_option("--format", a->traj_format, "Trajectory format")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--merge", a->merge,
                "Merge points closer than this (map units, or Nx median spacing)")
      ->capture_default_str();
  c->add_option("--behind", a->behind, "The solid vote's distance behind each point")
      ->capture_default_str();
  c->add_option("--max-edge", a->max_edge, "Remove triangles with a longer edge (0: none)")
      ->capture_default_str();
  c->add_option("--min-component", a->min_component,
                "Remove components of fewer triangles (0: none)")
      ->capture_default_str();
  c->add_option("--quality", a->quality, "Surface-quality weight (one ray's vote = 1)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  c->add_option("--unseen", a->unseen, "Solid prior of space no ray entered (one ray's vote = 1)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  c->add_option("--max-memory-mb", a->max_memory_mb,
                "Refuse inputs whose estimated peak memory is larger (MiB)")
      ->capture_default_str();
  c->add_option("--samples", a->samples, "Also write points sampled on the mesh to this cloud");
  c->add_option("--sample-spacing", a->sample_spacing, "Spacing of --samples")
      ->capture_default_str();
  add_globals(c, g);
  c->footer(
      "Example:\n  slampost mesh map.ply mesh.ply --keyframes keyframes.txt --samples "
      "mesh_points.ply\nSee docs/MESH.md.");
  return {c, [&g, a] { return run_mesh(g, *a); }};
}

}  // namespace slampost::cli
