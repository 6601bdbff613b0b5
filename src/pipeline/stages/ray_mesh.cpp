// The ray-cut mesh as an upsampler (mesh/mesh.hpp, docs/MESH.md): the surface cut from the
// input's Delaunay tetrahedra by the keyframes' rays, sampled uniformly; the whole definition of
// the stage. The mesh itself goes on in StageResult::mesh (process writes it as mesh.ply).
#include <algorithm>
#include <memory>

#include "slampost/core/mesh_sampling.hpp"
#include "slampost/mesh/mesh.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  r.name = "upsample:mesh";
  const Trajectory& kf = keyframes_of(s, ctx);
  mesh::RayMeshParams p;
  // Every length resolves against the stage's input (as every stage's), then goes in absolute.
  p.merge_radius = {resolved(s, "merge_radius", base), false};
  p.behind = {resolved(s, "behind", base), false};
  p.max_edge = {resolved(s, "max_edge", base), false};
  p.min_component_faces = static_cast<std::size_t>(s.integer("min_component_faces"));
  p.quality_weight = s.number("quality_weight");
  p.unseen_weight = s.number("unseen_weight");
  p.max_memory_bytes = static_cast<std::size_t>(s.number("max_memory_mb")) << 20;
  p.parallel = ctx.parallel;
  mesh::RayMeshResult m = mesh::ray_cut_mesh(cloud, {}, kf, p);
  auto tm = std::make_shared<TriangleMesh>();
  tm->vertices.positions = std::move(m.vertices);
  tm->triangles = std::move(m.faces);
  const double spacing = std::max(resolved(s, "sample_spacing", base), ctx.target_spacing);
  r.mls.cloud.positions =
      sample_mesh_surface(*tm, spacing, static_cast<std::size_t>(s.number("max_points")));
  r.mls.input_points = cloud.size();
  r.mesh = std::move(tm);
  const mesh::RayMeshCounts& c = m.counts;
  r.parameters = {{"merge_radius", m.merge_radius},
                  {"behind", m.behind},
                  {"max_edge", m.max_edge},
                  {"min_component_faces", static_cast<double>(p.min_component_faces)},
                  {"quality_weight", p.quality_weight},
                  {"unseen_weight", p.unseen_weight},
                  {"sample_spacing", spacing}};
  r.statistics = {{"merged_points", static_cast<double>(c.merged_points)},
                  {"tetrahedra", static_cast<double>(c.tetrahedra)},
                  {"rays", static_cast<double>(c.rays)},
                  {"rays_lost", static_cast<double>(c.rays_lost)},
                  {"rays_from_lists", static_cast<double>(c.rays_from_lists)},
                  {"rays_from_attribute", static_cast<double>(c.rays_from_attribute)},
                  {"rays_from_nearest", static_cast<double>(c.rays_from_nearest)},
                  {"free_cells", static_cast<double>(c.free_cells)},
                  {"solid_cells", static_cast<double>(c.solid_cells)},
                  {"faces_cut", static_cast<double>(c.faces_cut)},
                  {"removed_long", static_cast<double>(c.removed_long)},
                  {"removed_small", static_cast<double>(c.removed_small)},
                  {"mesh_vertices", static_cast<double>(r.mesh->vertices.size())},
                  {"mesh_faces", static_cast<double>(r.mesh->triangles.size())},
                  {"components", static_cast<double>(c.components)},
                  {"seconds_delaunay", m.seconds.delaunay},
                  {"seconds_rays", m.seconds.rays},
                  {"seconds_cut", m.seconds.cut}};
  if (r.mesh->triangles.empty())
    r.warnings.push_back("stage 'mesh': no triangle is left, so the map is empty (the cut made " +
                         std::to_string(c.faces_cut) +
                         "; max_edge and min_component_faces removed the rest)");
}

/// Cost of one setting in the sweep plan: the Delaunay and the max-flow over every point.
double cost(const Stage&) {
  return 20.0;
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "ray-cut mesh: the input's Delaunay tetrahedra labelled free or solid by the keyframes' rays "
    "(a minimum cut), the surface between them sampled uniformly (docs/MESH.md)";

StageType ray_mesh() {
  const mesh::RayMeshParams d;
  std::vector<ParamSpec> params{
      length("merge_radius", d.merge_radius, true, "merge points closer than this first"),
      length("behind", d.behind, true,
             "the solid vote's distance behind each point, along its ray"),
      length("max_edge", d.max_edge, false, "remove triangles with a longer edge (0: none)"),
      integer("min_component_faces", static_cast<double>(d.min_component_faces), 0, 1e9,
              "remove connected components of fewer triangles (0: none)"),
      number("quality_weight", d.quality_weight, 0, 1e6,
             "Labatut's surface-quality term per facet (one ray's vote = 1)"),
      number("unseen_weight", d.unseen_weight, 0, 1e6,
             "solid prior of space no ray entered (one ray's vote = 1)"),
      integer("max_memory_mb", static_cast<double>(d.max_memory_bytes >> 20), 1, 1e9,
              "refuse inputs whose estimated peak memory is larger (MiB)"),
      length("sample_spacing", {1.0, true}, true, "spacing of the output samples on the mesh"),
      number("max_points", 20'000'000, 1, 1e9, "at most this many samples (the spacing grows)")};
  const std::vector<ParamSpec> fs = free_space_params();
  params.insert(params.end(), fs.begin(), fs.end());
  StageType t = stage_type_of("mesh", StageRole::Upsampler, kSummary, params, true);
  t.run = run;
  t.cost = cost;
  t.label_params = {"behind", "quality_weight", "unseen_weight"};
  t.short_names = {{"quality_weight", "q"}, {"unseen_weight", "u"}};
  t.example =
      "map.ply mesh-samples.ply --method mesh --keyframes keyframes.txt --sample-spacing 1x";
  return t;
}

}  // namespace slampost::pipeline::stages
