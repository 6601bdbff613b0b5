// The process report: data from a run or an output folder, renders, and the page's data block.
#include "slampost/report/report.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "page.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/render/render.hpp"

namespace slampost::report {

namespace {

using json = nlohmann::ordered_json;

std::string base64(const void* data, std::size_t n) {
  static constexpr char k[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* b = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const unsigned v = (b[i] << 16) | (i + 1 < n ? b[i + 1] << 8 : 0) | (i + 2 < n ? b[i + 2] : 0);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < n ? k[(v >> 6) & 63] : '=';
    out += i + 2 < n ? k[v & 63] : '=';
  }
  return out;
}

/// Large strings (base64 data) kept out of the JSON serializer, which would check every
/// character for escapes. The JSON holds a placeholder object {"\u0001blob": N}, replaced after
/// dump() by the N-th string in quotes (base64 and data URIs need no escaping). No text of the
/// data can forge one: inside a JSON string every quote is escaped, so `{"` followed by the
/// escaped control character only occurs where an object starts, and the objects read from a
/// file (the summary) lose their keys that start with a control character (without_control_keys).
class Blobs {
 public:
  json put(std::string s) {
    v_.push_back(std::move(s));
    return json{
        {"\x01"
         "blob",
         v_.size() - 1}};  // "\x01blob" would read as \x01b
  }
  std::string fill(const std::string& dumped) const {
    std::string out;
    std::size_t size = dumped.size();
    for (const auto& b : v_) size += b.size();
    out.reserve(size);
    const std::string key = "{\"\\u0001blob\":";
    std::size_t at = 0, filled = 0;
    for (std::size_t p; (p = dumped.find(key, at)) != std::string::npos;) {
      const std::size_t end = dumped.find('}', p);
      const std::string digits =
          end == std::string::npos ? "" : dumped.substr(p + key.size(), end - p - key.size());
      if (digits.empty() || digits.size() > 9 ||
          digits.find_first_not_of("0123456789") != std::string::npos ||
          std::stoul(digits) >= v_.size())
        throw Error("report: a malformed data placeholder (a slampost bug)");
      const std::size_t k = std::stoul(digits);
      out.append(dumped, at, p - at);
      out += '"';
      out += v_[k];
      out += '"';
      at = end + 1;
      ++filled;
    }
    if (filled != v_.size())
      throw Error("report: " + std::to_string(filled) + " data placeholders for " +
                  std::to_string(v_.size()) + " blobs (a slampost bug)");
    out.append(dumped, at, std::string::npos);
    return out;
  }

 private:
  std::vector<std::string> v_;
};

json png_uri(const render::Image& im, Blobs& blobs) {
  const std::string png = render::encode_png(im);
  return blobs.put("data:image/png;base64," + base64(png.data(), png.size()));
}

/// A cloud for the viewer: every `stride`-th point, positions quantised to 16 bits over its box,
/// and optionally a per-point value quantised to 16 bits over [0, value_max].
json viewer_cloud(const std::string& name, const PointCloud& c, std::size_t stride,
                  const std::string& color, Blobs& blobs,
                  const std::vector<double>* values = nullptr) {
  json j = {{"name", name}, {"color", color}, {"points", c.size()}};
  std::vector<std::uint16_t> q;
  std::vector<std::uint16_t> v;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(0), hi = lo;
  if (!c.empty()) {
    const BoundingBox b = bounding_box(c);
    lo = b.min, hi = b.max;
  }
  const Eigen::Vector3f ext = (hi - lo).cwiseMax(1e-30f);
  double vmax = 0;
  if (values)
    for (std::size_t i = 0; i < c.size(); i += stride) vmax = std::max(vmax, (*values)[i]);
  for (std::size_t i = 0; i < c.size(); i += stride) {
    for (int a = 0; a < 3; ++a) {
      const float t = (c.positions[i][a] - lo[a]) / ext[a];
      q.push_back(static_cast<std::uint16_t>(std::clamp(t, 0.0f, 1.0f) * 65535.0f + 0.5f));
    }
    if (values)
      v.push_back(static_cast<std::uint16_t>(
          vmax > 0 ? std::clamp((*values)[i] / vmax, 0.0, 1.0) * 65535.0 + 0.5 : 0.0));
  }
  j["shown"] = q.size() / 3;
  j["min"] = {lo.x(), lo.y(), lo.z()};
  j["max"] = {hi.x(), hi.y(), hi.z()};
  // Little endian, as the page reads it.
  j["q"] = blobs.put(base64(q.data(), q.size() * sizeof(std::uint16_t)));
  if (values) {
    j["value_max"] = vmax;
    j["values"] = blobs.put(base64(v.data(), v.size() * sizeof(std::uint16_t)));
  }
  return j;
}

/// A mesh for the viewer: its vertices as viewer_cloud's (16 bits over its box), its triangles
/// as little-endian uint32 indices; only the first max_viewer_faces triangles (the rest noted).
json viewer_mesh(const TriangleMesh& m, const ReportParams& p, Blobs& blobs) {
  json j = viewer_cloud("mesh", m.vertices, 1, "#3060c0", blobs);
  const std::size_t shown = std::min(m.triangles.size(), p.max_viewer_faces);
  j["faces"] = m.triangles.size();
  j["faces_shown"] = shown;
  j["f"] = blobs.put(base64(m.triangles.data(), shown * sizeof(m.triangles.front())));
  return j;
}

/// A width x height image with row 0 at the top (the largest v): paint(i, v, px) fills the three
/// bytes px of cell (i, v).
template <class Paint>
render::Image cell_image(std::size_t width, std::size_t height, Paint paint) {
  render::Image im;
  im.width = static_cast<int>(width);
  im.height = static_cast<int>(height);
  im.rgb.resize(width * height * 3);
  for (std::size_t row = 0; row < height; ++row)
    for (std::size_t i = 0; i < width; ++i)
      paint(i, height - 1 - row, &im.rgb[(row * width + i) * 3]);
  return im;
}

/// The 2D grid as an image: occupied black, free white, unknown grey; row 0 at the top (the
/// largest v), as map.pgm.
render::Image grid_image(const octo::OccupancyGrid& g) {
  return cell_image(g.width, g.height, [&](std::size_t i, std::size_t y, std::uint8_t* px) {
    const std::int8_t c = g.at(i, y);
    const std::uint8_t v = c == octo::kGridOccupied ? 0 : c == octo::kGridFree ? 254 : 205;
    std::memset(px, v, 3);
  });
}

/// The costmap as an image: lethal black, inscribed red, inflated costs from white to orange by
/// cost, free white; row 0 at the top, as costmap.pgm.
render::Image costmap_image(const octo::Costmap& c) {
  return cell_image(c.width, c.height, [&](std::size_t i, std::size_t y, std::uint8_t* px) {
    const int v = c.at(i, y);
    if (v == octo::kCostLethal) {
      px[0] = px[1] = px[2] = 0;
    } else if (v == octo::kCostInscribed) {
      px[0] = 200, px[1] = 30, px[2] = 30;
    } else {
      px[0] = 255;
      px[1] = static_cast<std::uint8_t>(255 - v * 0.55);
      px[2] = static_cast<std::uint8_t>(255 - v);
    }
  });
}

/// The ESDF slice: occupied black, then dark red near the obstacles to pale yellow at
/// esdf_shown_max and beyond, grey where no cell is occupied; row 0 at the top.
render::Image esdf_image(const ProcessReportData& d) {
  const octo::OccupancyGrid& g = *d.esdf_layout;
  return cell_image(g.width, g.height, [&](std::size_t i, std::size_t y, std::uint8_t* px) {
    const float v = d.esdf_values[y * g.width + i];
    if (!std::isfinite(v)) {
      px[0] = px[1] = px[2] = 128;
    } else if (v == 0.0f) {
      px[0] = px[1] = px[2] = 0;
    } else {
      const double t = std::min(1.0, v / d.esdf_shown_max);
      px[0] = static_cast<std::uint8_t>(110 + 145 * std::sqrt(t));
      px[1] = static_cast<std::uint8_t>(20 + 230 * t);
      px[2] = static_cast<std::uint8_t>(30 + 170 * t * t);
    }
  });
}

json renders(const ProcessReportData& d, const ReportParams& p, Blobs& blobs) {
  json out = json::array();
  for (const Panel& panel : process_report_renders(d, p))
    out.push_back({{"title", panel.title}, {"src", png_uri(panel.image, blobs)}});
  return out;
}

/// The box the viewer's camera is fitted to: the 0.5 and 99.5 percentiles per axis of the raw
/// and final maps' points (as the renders: a few far outliers do not shrink the map to a dot).
json view_box(const ProcessReportData& d) {
  std::array<std::vector<float>, 3> v;
  auto add = [&](const PointCloud& c) {
    const std::size_t step = std::max<std::size_t>(1, c.size() / 100000);
    for (std::size_t i = 0; i < c.size(); i += step)
      for (int a = 0; a < 3; ++a) v[static_cast<std::size_t>(a)].push_back(c.positions[i][a]);
  };
  if (d.raw) add(*d.raw);
  add(d.final);
  if (v[0].empty()) return nullptr;
  json lo = json::array(), hi = json::array();
  for (auto& x : v) {
    const auto at = [&x](double q) {
      const auto k = static_cast<std::ptrdiff_t>(q * static_cast<double>(x.size() - 1));
      std::nth_element(x.begin(), x.begin() + k, x.end());
      return x[static_cast<std::size_t>(k)];
    };
    lo.push_back(at(0.005));
    hi.push_back(at(0.995));
  }
  return {{"min", lo}, {"max", hi}};
}

}  // namespace

octo::OccupancyGrid report_slice(const octo::OccupancyMap& map, const Trajectory& path, UpAxis up,
                                 double* height) {
  if (path.empty()) return {};
  std::vector<double> h;
  h.reserve(path.size());
  for (const auto& q : path.positions) h.push_back(height_of(q, up));
  std::nth_element(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(h.size() / 2), h.end());
  const double mid = h[h.size() / 2], res = map.resolution();
  if (height) *height = mid;
  octo::GridParams gp;
  gp.up = up;
  // One layer of cells: those whose height range holds mid (a band of a thousandth of a cell).
  gp.band_min = mid - 1e-3 * res;
  gp.band_max = mid;
  return octo::project_grid(map, gp);
}

void esdf_slice(const octo::Esdf& e, const Trajectory& path, UpAxis up, double radius,
                ProcessReportData& d) {
  if (e.distance.empty() || path.empty()) return;
  std::vector<double> h;
  for (const auto& p : path.positions) h.push_back(p[up_index(up)]);
  std::nth_element(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(h.size() / 2), h.end());
  const int a = up_index(up);
  const std::size_t n[3] = {e.nx, e.ny, e.nz};
  const double layer = std::floor((h[h.size() / 2] - e.origin[a]) / e.resolution);
  if (layer < 0 || layer >= static_cast<double>(n[a])) return;
  const auto k = static_cast<std::size_t>(layer);
  const auto [u, v] = plane_axes(up);
  octo::OccupancyGrid g;
  g.resolution = e.resolution;
  g.width = n[u];
  g.height = n[v];
  g.origin_u = e.origin[u];
  g.origin_v = e.origin[v];
  g.up = up;
  d.esdf_values.assign(g.width * g.height, 0.0f);
  for (std::size_t j = 0; j < g.height; ++j)
    for (std::size_t i = 0; i < g.width; ++i) {
      std::size_t idx[3];
      idx[a] = k, idx[u] = i, idx[v] = j;
      d.esdf_values[j * g.width + i] = e.at(idx[0], idx[1], idx[2]);
    }
  d.esdf_layout = g;
  d.esdf_height = (layer + 0.5) * e.resolution + e.origin[a];
  d.esdf_shown_max = std::max(10 * e.resolution, 2 * radius);
}

void fill_ape_series(const Trajectory& ref, const Trajectory& est, const align::Association& a,
                     ProcessReportData& d) {
  d.ape_time.clear();
  d.ape_error.clear();
  d.ape_by_index = a.by_index || est.stamps.size() != est.size();
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::size_t ri = a.ref[i], ei = a.est[i];
    if (ri >= ref.size() || ei >= est.size()) continue;
    d.ape_time.push_back(d.ape_by_index
                             ? static_cast<double>(i)
                             : (est.stamps[ei] - est.stamps[a.est[0]]) * a.est_stamp_scale);
    d.ape_error.push_back((ref.positions[ri] - est.positions[ei]).norm());
  }
}

ProcessReportData report_data(const pipeline::Inputs& in, const pipeline::Result& r,
                              const nlohmann::ordered_json& summary) {
  ProcessReportData d;
  d.summary = summary;
  d.raw = r.raw_map;
  d.final = r.map;
  d.removed = r.removed;
  if (r.mesh) d.mesh = *r.mesh;
  d.trajectory = in.groundtruth ? *in.groundtruth : r.keyframes;
  if (in.groundtruth && r.alignment)
    fill_ape_series(*in.groundtruth, r.keyframes, r.alignment->association, d);
  if (r.final.eval && r.final.eval->accuracy.size() == r.map.size())
    d.final_accuracy = r.final.eval->accuracy;
  d.grid = r.grid;
  d.costmap = r.costmap;
  if (r.esdf) esdf_slice(*r.esdf, d.trajectory, d.up, r.final.planning.robot.radius, d);
  // The world's up axis as the configuration gave it (also without an octree).
  if (summary.contains("up") && summary["up"].is_string())
    d.up = up_axis_from_string(summary["up"].get<std::string>());
  if (r.octomap) d.slice = report_slice(*r.octomap, d.trajectory, d.up, &d.slice_height);
  return d;
}

namespace {
/// `j` without the object keys that start with a control character, at any depth: slampost
/// writes none, and a forged "\u0001blob" key would read as a data placeholder.
json without_control_keys(const json& j) {
  if (j.is_array()) {
    json out = json::array();
    for (const auto& e : j) out.push_back(without_control_keys(e));
    return out;
  }
  if (!j.is_object()) return j;
  json out = json::object();
  for (const auto& [k, v] : j.items())
    if (k.empty() || static_cast<unsigned char>(k[0]) >= 0x20) out[k] = without_control_keys(v);
  return out;
}
}  // namespace

std::vector<Panel> process_report_renders(const ProcessReportData& d, const ReportParams& p) {
  std::vector<Panel> out;
  const Trajectory* path = d.trajectory.empty() ? nullptr : &d.trajectory;
  // Metres once aligned to a ground truth; a map without one has its own units.
  const std::string units = d.summary.contains("units") && d.summary["units"].is_string()
                                ? (d.summary["units"] == "m" ? "m" : "map units")
                            : d.summary.contains("alignment") ? "m"
                                                              : "units";
  auto shot = [&](const std::string& title, render::View view, std::vector<render::Layer> layers,
                  const std::string& label) {
    render::RenderParams rp;
    rp.width = p.render_width;
    rp.height = p.render_height;
    rp.view = view;
    rp.layers = std::move(layers);
    rp.trajectory = path;
    rp.bar_label = label;
    rp.units = units;
    rp.bar_units = units;  // height and the distance to the reference are both lengths
    rp.up = d.up;
    rp.parallel = p.parallel;
    out.push_back({title, render::render(rp).image});
  };
  render::Layer grey{nullptr, render::ColorMode::Fixed, "", {150, 150, 150}, -1};
  // The removed points are raw points too: drawn over the others, or the raw map hides them.
  render::Layer red{&d.removed, render::ColorMode::Fixed, "", {220, 30, 30}, 1, true};
  render::Layer height{&d.final, render::ColorMode::Height, "", {}, -1};
  if (d.raw && !d.raw->empty()) {
    grey.cloud = &*d.raw;
    std::vector<render::Layer> before = {grey};
    if (!d.removed.empty()) before.push_back(red);
    shot("Raw map (grey) and the points the filters removed (red), top", render::View::Top, before,
         "");
  }
  if (!d.final.empty()) {
    std::vector<render::Layer> after = {height};
    if (!d.removed.empty()) after.push_back(red);
    shot("Final map by height, removed points red, top", render::View::Top, after, "");
    shot("Final map by height, perspective", render::View::Perspective, {height}, "");
    if (d.final_accuracy.size() == d.final.size()) {
      PointCloud err = d.final;
      err.add_attribute("accuracy", ScalarType::Float32).values = d.final_accuracy;
      const render::Layer e{&err, render::ColorMode::Attribute, "accuracy", {}, -1};
      shot("Final map by distance to the reference (accuracy), top", render::View::Top, {e},
           "distance to reference");
    }
  }
  return out;
}

std::string process_report_html(const ProcessReportData& d, const ReportParams& p) {
  if (p.max_viewer_points == 0) throw ParameterError("report: max_viewer_points must be > 0");
  json data;
  data["summary"] = without_control_keys(d.summary);
  data["notes"] = d.notes;
  Blobs blobs;
  data["renders"] = renders(d, p, blobs);
  if (d.grid && d.grid->width > 0)
    data["grid"] = {{"src", png_uri(grid_image(*d.grid), blobs)},
                    {"width", d.grid->width},
                    {"height", d.grid->height},
                    {"resolution", d.grid->resolution}};
  if (d.esdf_layout && d.esdf_layout->width > 0)
    data["esdf"] = {{"src", png_uri(esdf_image(d), blobs)},
                    {"width", d.esdf_layout->width},
                    {"height", d.esdf_layout->height},
                    {"resolution", d.esdf_layout->resolution},
                    {"at", d.esdf_height},
                    {"shown_max", d.esdf_shown_max}};
  if (d.costmap && d.costmap->width > 0)
    data["costmap"] = {{"src", png_uri(costmap_image(*d.costmap), blobs)},
                       {"width", d.costmap->width},
                       {"height", d.costmap->height},
                       {"resolution", d.costmap->resolution},
                       {"inscribed_radius", d.costmap->params.inscribed_radius},
                       {"inflation_radius", d.costmap->params.inflation_radius},
                       {"cost_scaling_factor", d.costmap->params.cost_scaling_factor}};
  if (!d.ape_error.empty())
    data["ape"] = {{"t", d.ape_time}, {"error", d.ape_error}, {"by_index", d.ape_by_index}};
  if (d.slice && d.slice->width > 0)
    data["slice"] = {{"src", png_uri(grid_image(*d.slice), blobs)},
                     {"width", d.slice->width},
                     {"height", d.slice->height},
                     {"resolution", d.slice->resolution},
                     {"at", d.slice_height}};
  const std::size_t total = (d.raw ? d.raw->size() : 0) + d.final.size() + d.removed.size();
  const std::size_t stride =
      std::max<std::size_t>(1, (total + p.max_viewer_points - 1) / p.max_viewer_points);
  json clouds = json::array();
  if (d.raw) clouds.push_back(viewer_cloud("raw", *d.raw, stride, "#969696", blobs));
  clouds.push_back(
      viewer_cloud("final", d.final, stride, "#3060c0", blobs,
                   d.final_accuracy.size() == d.final.size() ? &d.final_accuracy : nullptr));
  clouds.push_back(viewer_cloud("removed", d.removed, stride, "#dc1e1e", blobs));
  data["clouds"] = clouds;
  if (d.mesh && !d.mesh->triangles.empty()) data["mesh"] = viewer_mesh(*d.mesh, p, blobs);
  data["view"] = view_box(d);
  data["up"] = {{"axis", up_index(d.up)}, {"sign", up_sign(d.up)}};
  data["stride"] = stride;
  json path = json::array();
  const std::size_t pstride = std::max<std::size_t>(1, d.trajectory.size() / 5000);
  for (std::size_t i = 0; i < d.trajectory.size(); i += pstride) {
    const auto& q = d.trajectory.positions[i];
    path.push_back({q.x(), q.y(), q.z()});
  }
  data["trajectory"] = path;
  return detail::page(blobs.fill(data.dump()));
}

}  // namespace slampost::report
