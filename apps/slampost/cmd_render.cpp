// slampost render: a PNG of one or more clouds (parse, call the library, print).
#include <memory>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/render/render.hpp"

namespace slampost::cli {

namespace {

struct RenderArgs {
  std::vector<std::string> clouds, colors;
  std::string out, view = "perspective", trajectory, units = "m", label, up = "+z", bar_units;
  int width = 1200, height = 900, point_radius = -1;
  bool no_color_bar = false, no_scale_bar = false, on_top = false;
};

int run_render(const Globals& g, const RenderArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  if (a.colors.size() > a.clouds.size())
    throw ParameterError("--color given " + std::to_string(a.colors.size()) + " times for " +
                         std::to_string(a.clouds.size()) + " clouds");
  std::vector<fs::path> inputs(a.clouds.begin(), a.clouds.end());
  if (!a.trajectory.empty()) inputs.emplace_back(a.trajectory);
  io::check_outputs(std::vector<fs::path>{a.out}, inputs);
  std::vector<PointCloud> clouds;
  for (const auto& c : a.clouds)
    clouds.push_back(
        io::read_cloud(c, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}}).cloud);
  render::RenderParams p;
  p.width = a.width;
  p.height = a.height;
  p.view = render::view_from_string(a.view);
  p.up = up_axis_from_string(a.up);
  p.units = a.units;
  p.bar_label = a.label;
  p.bar_units = a.bar_units;
  p.color_bar = !a.no_color_bar;
  p.scale_bar = !a.no_scale_bar;
  p.parallel = Parallel{g.threads};
  static const char* const others[] = {"grey", "red", "blue", "orange", "purple", "green"};
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    render::Layer l;
    l.cloud = &clouds[i];
    l.point_radius = a.point_radius;
    l.on_top = a.on_top && i > 0;
    // Default: the first cloud by height, the others in fixed colours.
    const std::string c =
        i < a.colors.size() ? a.colors[i] : (i == 0 ? "height" : others[(i - 1) % 6]);
    if (c == "height") {
      l.color = render::ColorMode::Height;
    } else if (c.rfind("attribute:", 0) == 0) {
      l.color = render::ColorMode::Attribute;
      l.attribute = c.substr(10);
    } else {
      l.color = render::ColorMode::Fixed;
      l.fixed = render::parse_color(c);
    }
    p.layers.push_back(l);
  }
  Trajectory traj;
  if (!a.trajectory.empty()) {
    traj = io::read_trajectory(a.trajectory).trajectory;
    p.trajectory = &traj;
  }
  const render::RenderResult r = render::render(p);
  render::write_png(a.out, r.image, inputs);
  json j;
  j["command"] = "render";
  j["output"] = a.out;
  j["view"] = a.view;
  j["width"] = r.image.width;
  j["height"] = r.image.height;
  std::size_t n = 0;
  for (const auto& c : clouds) n += c.size();
  j["points"] = n;
  j["points_drawn"] = r.points_drawn;
  j["value_min"] = r.value_min;
  j["value_max"] = r.value_max;
  if (r.orthographic) j["units_per_pixel"] = r.units_per_pixel;
  j["seconds"] = since(t0);
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s: %s view of %zu points (%zu drawn), %dx%d\n", a.out.c_str(),
                a.view.c_str(), n, r.points_drawn, r.image.width, r.image.height);
  emit(g, j, buf);
  return 0;
}

}  // namespace

Command add_render_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<RenderArgs>();
  CLI::App* sub = app.add_subcommand("render", "Render clouds to a PNG (no display or GPU needed)");
  sub->add_option("clouds", a->clouds, "Clouds to draw together (PLY, PCD, XYZ, ...)")->required();
  sub->add_option("-o,--output", a->out, "The PNG to write")->required();
  sub->add_option("--view", a->view, "top, front, side or perspective")
      ->check(CLI::IsMember({"top", "front", "side", "perspective"}));
  sub->add_option("--color", a->colors,
                  "Per cloud, in order: height, attribute:NAME, a colour name or #rrggbb "
                  "(default: the first by height, the others grey, red, blue, ...)");
  sub->add_option("--trajectory", a->trajectory, "A trajectory drawn as a polyline");
  sub->add_option("--up", a->up,
                  "The world axis that points up: +z (default), -y (KITTI), ...; the views and "
                  "the height colours follow it")
      ->check(CLI::IsMember(kUpAxes));
  sub->add_option("--width", a->width, "Pixels")->check(CLI::Range(16, 8192));
  sub->add_option("--height", a->height, "Pixels")->check(CLI::Range(16, 8192));
  sub->add_option("--point-radius", a->point_radius,
                  "Splat half-width in pixels (-1: 1 below 2,000,000 points, else 0)")
      ->check(CLI::Range(-1, 32));
  sub->add_option("--units", a->units, "Unit label of the scale bar (default m)");
  sub->add_option("--label", a->label, "Title of the colour bar");
  sub->add_option("--bar-units", a->bar_units,
                  "Unit of the colour bar's values, after its title (default: --units for "
                  "height, none for an attribute)");
  sub->add_flag("--on-top", a->on_top,
                "Draw the clouds after the first over it, whatever their depth (removed points "
                "over the map they came from)");
  sub->add_flag("--no-color-bar", a->no_color_bar, "Leave the colour bar out");
  sub->add_flag("--no-scale-bar", a->no_scale_bar, "Leave the scale bar out");
  add_globals(sub, g);
  sub->footer(
      "Examples:\n"
      "  slampost render out/demo/result/map.ply -o map.png --view top\n"
      "  slampost render map.ply outliers.ply --color grey --color red --on-top --view top -o "
      "outliers.png\n"
      "  slampost render map.ply --color attribute:observations --trajectory keyframes.txt -o "
      "obs.png");
  return {sub, [&g, a] { return run_render(g, *a); }};
}

}  // namespace slampost::cli
