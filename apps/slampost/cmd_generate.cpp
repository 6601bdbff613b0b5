// slampost generate: a deterministic sample of an analytic surface (argument handling and
// printing only).
#include "cli_common.hpp"
#include "slampost/io/file.hpp"
#include "slampost/sim/shapes.hpp"

namespace slampost::cli {

namespace {

struct GenerateArgs {
  std::string out, shape = "planes";
  sim::ShapeParams p;
  bool ascii = false;
  GenerateArgs() {
    p.shape = sim::Shape::Planes;
    p.points = 20000;
    p.noise = 0.002;
    p.outlier_fraction = 0.05;
  }
};

int run_generate(const Globals& g, GenerateArgs& a) {
  sim::ShapeParams& gp = a.p;
  gp.shape = a.shape == "sphere"  ? sim::Shape::Sphere
             : a.shape == "plane" ? sim::Shape::Plane
             : a.shape == "cube"  ? sim::Shape::Cube
                                  : sim::Shape::Planes;
  const auto t0 = std::chrono::steady_clock::now();
  io::check_outputs(std::vector<fs::path>{a.out}, {});
  const PointCloud c = sim::sample_shape(gp);
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.encoding = a.ascii ? io::Encoding::Ascii : io::Encoding::Default;
  io::write_cloud(a.out, c, wo);
  json j;
  j["output"] = a.out;
  j["shape"] = a.shape;
  j["output_points"] = c.size();
  j["surface_points"] = gp.points;
  j["outliers"] = c.size() - gp.points;
  j["noise"] = gp.noise;
  j["seed"] = gp.seed;
  j["seconds"] = since(t0);
  emit(g, j,
       a.out + ": " + std::to_string(c.size()) + " points (" +
           std::to_string(c.size() - gp.points) + " labelled outliers)\n");
  return 0;
}

}  // namespace

Command add_generate_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<GenerateArgs>();
  sim::ShapeParams& gp = a->p;
  CLI::App* c = app.add_subcommand(
      "generate", "Write a deterministic sample of an analytic surface with labelled outliers");
  c->add_option("OUT", a->out, "Output cloud file")->required();
  c->add_option("--shape", a->shape, "sphere, plane, cube (volume) or planes (room corner)")
      ->check(CLI::IsMember({"sphere", "plane", "cube", "planes"}));
  c->add_option("--points", gp.points, "Surface points")->check(CLI::PositiveNumber);
  c->add_option("--size", gp.size, "Radius or edge length (units)")->check(CLI::PositiveNumber);
  c->add_option("--noise", gp.noise, "Gaussian noise std along the normal (units)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--outliers", gp.outlier_fraction, "Uniform outliers as a fraction of --points")
      ->check(CLI::Range(0.0, 10.0));
  c->add_option("--seed", gp.seed, "Random seed");
  c->add_flag("--ascii", a->ascii, "ASCII encoding");
  c->footer(
      "Example:\n  slampost generate sample.ply --shape sphere --points 100000 --noise 0.001 "
      "--seed 7");
  add_globals(c, g);
  return {c, [a, &g] { return run_generate(g, *a); }};
}

}  // namespace slampost::cli
