#include "slampost/octomap/grid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::octo {

namespace {

void validate(const GridParams& p) {
  if (!std::isfinite(p.band_min) || !std::isfinite(p.band_max) || !(p.band_min < p.band_max))
    throw ParameterError("grid height band must be finite with min < max (got " +
                         std::to_string(p.band_min) + " .. " + std::to_string(p.band_max) + ")");
  if (!(p.inflation >= 0) || !std::isfinite(p.inflation))
    throw ParameterError("grid inflation must be a finite length >= 0");
  if (p.max_cells == 0) throw ParameterError("grid max_cells must be at least 1");
}

/// Whether a leaf's height range overlaps (band_min, band_max].
bool in_band(const Leaf& l, const GridParams& p) {
  const double h = height_of(l.centre, p.up), half = l.size / 2.0, eps = 1e-6 * l.size;
  return h + half > p.band_min + eps && h - half <= p.band_max + eps;
}

/// Occupied cells grown by `radius` (cell-centre distances), counted in g.inflated.
void inflate(OccupancyGrid& g, double radius) {
  const auto r = static_cast<long>(std::floor(radius / g.resolution));
  if (r <= 0) return;
  const std::vector<std::int8_t> src = g.cells;
  const double r2 = (radius / g.resolution) * (radius / g.resolution);
  const auto W = static_cast<long>(g.width), H = static_cast<long>(g.height);
  for (long j = 0; j < H; ++j)
    for (long i = 0; i < W; ++i) {
      if (src[static_cast<std::size_t>(j * W + i)] != kGridOccupied) continue;
      for (long dj = -r; dj <= r; ++dj)
        for (long di = -r; di <= r; ++di) {
          const long x = i + di, y = j + dj;
          if (x < 0 || y < 0 || x >= W || y >= H) continue;
          if (static_cast<double>(di * di + dj * dj) > r2) continue;
          std::int8_t& c = g.cells[static_cast<std::size_t>(y * W + x)];
          if (c != kGridOccupied) c = kGridOccupied, ++g.inflated;
        }
    }
}

}  // namespace

OccupancyGrid project_grid(const OccupancyMap& map, const GridParams& p) {
  validate(p);
  OccupancyGrid g;
  g.resolution = map.resolution();
  g.up = p.up;
  const std::array<int, 2> axes = plane_axes(p.up);
  const int u = axes[0], v = axes[1];
  // The key range of the leaves in the band.
  long umin = std::numeric_limits<long>::max(), vmin = umin, umax = -1, vmax = -1;
  std::vector<Leaf> band;
  map.for_each_leaf([&](const Leaf& l) {
    if (!in_band(l, p)) return;
    band.push_back(l);
    umin = std::min<long>(umin, l.key[u]);
    vmin = std::min<long>(vmin, l.key[v]);
    umax = std::max<long>(umax, l.key[u] + l.span - 1);
    vmax = std::max<long>(vmax, l.key[v] + l.span - 1);
  });
  if (band.empty()) return g;
  g.width = static_cast<std::size_t>(umax - umin + 1);
  g.height = static_cast<std::size_t>(vmax - vmin + 1);
  if (g.width * g.height > p.max_cells) {
    char b[320];
    std::snprintf(
        b, sizeof b,
        "the 2D grid of the band's %zu leaves would be %zu x %zu cells of %g (%.3g GB), "
        "more than the limit of %zu cells: raise it (slampost grid --max-cells), or leave "
        "the grid out (process --no-grid)",
        band.size(), g.width, g.height, g.resolution,
        static_cast<double>(g.width * g.height) * 1e-9, p.max_cells);
    throw ParameterError(b);
  }
  g.cells.assign(g.width * g.height, kGridUnknown);
  // liboctomap: key k holds [(k - 2^15) res, (k - 2^15 + 1) res).
  g.origin_u = static_cast<double>(umin - 32768) * g.resolution;
  g.origin_v = static_cast<double>(vmin - 32768) * g.resolution;
  for (const Leaf& l : band) {
    const std::int8_t value = l.occupied ? kGridOccupied : kGridFree;
    for (unsigned dj = 0; dj < l.span; ++dj)
      for (unsigned di = 0; di < l.span; ++di) {
        const auto i = static_cast<std::size_t>(l.key[u] + di - umin);
        const auto j = static_cast<std::size_t>(l.key[v] + dj - vmin);
        std::int8_t& c = g.cells[j * g.width + i];
        if (value == kGridOccupied || c == kGridUnknown) c = value;
      }
  }
  inflate(g, p.inflation);
  for (const std::int8_t c : g.cells) {
    g.occupied += c == kGridOccupied;
    g.free += c == kGridFree;
    g.unknown += c == kGridUnknown;
  }
  return g;
}

std::string grid_pgm(const OccupancyGrid& g) {
  std::string out = "P5\n# slampost occupancy grid, resolution " + std::to_string(g.resolution) +
                    "\n" + std::to_string(g.width) + " " + std::to_string(g.height) + "\n255\n";
  const std::size_t header = out.size();
  out.resize(header + g.width * g.height);
  for (std::size_t row = 0; row < g.height; ++row) {
    const std::size_t j = g.height - 1 - row;  // the first row is the top (largest v)
    for (std::size_t i = 0; i < g.width; ++i) {
      const std::int8_t c = g.at(i, j);
      out[header + row * g.width + i] = static_cast<char>(c == kGridOccupied ? 0
                                                          : c == kGridFree   ? 254
                                                                             : 205);
    }
  }
  return out;
}

std::string grid_yaml(const OccupancyGrid& g, const std::string& image) {
  char b[512];
  std::snprintf(b, sizeof b,
                "image: %s\nmode: trinary\nresolution: %.9g\norigin: [%.9g, %.9g, 0.0]\n"
                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
                image.c_str(), g.resolution, g.origin_u, g.origin_v);
  return b;
}

void write_grid(const OccupancyGrid& g, const std::filesystem::path& yaml_path,
                const std::vector<std::filesystem::path>& inputs) {
  std::filesystem::path pgm = yaml_path;
  pgm.replace_extension(".pgm");
  io::ensure_not_input(yaml_path, inputs);
  io::ensure_not_input(pgm, inputs);
  io::write_file_atomic(pgm, grid_pgm(g));
  io::write_file_atomic(yaml_path, grid_yaml(g, pgm.filename().string()));
}

Costmap inflate_costmap(const OccupancyGrid& g, const CostmapParams& p) {
  auto finite = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!finite(p.inscribed_radius) || !finite(p.inflation_radius))
    throw ParameterError("costmap radii must be finite lengths >= 0");
  if (p.inflation_radius < p.inscribed_radius)
    throw ParameterError("costmap inflation_radius (" + std::to_string(p.inflation_radius) +
                         ") is below the robot's radius (" + std::to_string(p.inscribed_radius) +
                         "): give --inflation-radius " + std::to_string(2 * p.inscribed_radius));
  if (!(p.cost_scaling_factor > 0) || !std::isfinite(p.cost_scaling_factor))
    throw ParameterError("costmap cost_scaling_factor must be a finite number > 0");
  Costmap c;
  c.resolution = g.resolution;
  c.origin_u = g.origin_u;
  c.origin_v = g.origin_v;
  c.width = g.width;
  c.height = g.height;
  c.params = p;
  c.cost.assign(g.width * g.height, kCostFree);
  if (g.width == 0 || !(g.resolution > 0)) return c;
  // Squared distances in cells to the nearest occupied cell, within Nav2's cellDistance.
  const auto reach = static_cast<long>(std::max(0.0, std::ceil(p.inflation_radius / g.resolution)));
  const auto W = static_cast<long>(g.width), H = static_cast<long>(g.height);
  const long none = std::numeric_limits<long>::max();
  std::vector<long> d2(g.cells.size(), none);
  for (long j = 0; j < H; ++j)
    for (long i = 0; i < W; ++i) {
      if (g.cells[static_cast<std::size_t>(j * W + i)] != kGridOccupied) continue;
      for (long y = std::max(0L, j - reach); y <= std::min(H - 1, j + reach); ++y)
        for (long x = std::max(0L, i - reach); x <= std::min(W - 1, i + reach); ++x) {
          const long e = (x - i) * (x - i) + (y - j) * (y - j);
          if (e > reach * reach) continue;
          long& t = d2[static_cast<std::size_t>(y * W + x)];
          t = std::min(t, e);
        }
    }
  for (std::size_t k = 0; k < d2.size(); ++k) {
    std::uint8_t& v = c.cost[k];
    if (d2[k] == none) {
      ++c.free;
      continue;
    }
    const double d = std::sqrt(static_cast<double>(d2[k])) * g.resolution;
    if (d2[k] == 0) {
      v = kCostLethal, ++c.lethal;
    } else if (d <= p.inscribed_radius) {
      v = kCostInscribed, ++c.inscribed;
    } else {
      const double f = std::exp(-p.cost_scaling_factor * (d - p.inscribed_radius));
      v = static_cast<std::uint8_t>((kCostInscribed - 1) * f);
      if (v > 0)
        ++c.inflated;
      else
        ++c.free;
    }
  }
  return c;
}

int costmap_value(std::uint8_t cost) {
  if (cost >= kCostLethal) return 100;
  return std::min(99, static_cast<int>(std::lround(static_cast<double>(cost) * 100.0 / 254.0)));
}

int costmap_grey(int value) {
  if (value >= 100) return 0;
  return 255 - static_cast<int>(std::lround(2.55 * 0.99 * value));
}

std::string costmap_pgm(const Costmap& c) {
  std::string out = "P5\n# slampost Nav2 costmap (map_server scale mode), resolution " +
                    std::to_string(c.resolution) + "\n" + std::to_string(c.width) + " " +
                    std::to_string(c.height) + "\n255\n";
  const std::size_t header = out.size();
  out.resize(header + c.width * c.height);
  for (std::size_t row = 0; row < c.height; ++row) {
    const std::size_t j = c.height - 1 - row;  // the first row is the top (largest v)
    for (std::size_t i = 0; i < c.width; ++i)
      out[header + row * c.width + i] =
          static_cast<char>(static_cast<unsigned char>(costmap_grey(costmap_value(c.at(i, j)))));
  }
  return out;
}

std::string costmap_yaml(const Costmap& c, const std::string& image) {
  char b[768];
  std::snprintf(b, sizeof b,
                "# Nav2 inflation layer: inflation_radius %.9g, cost_scaling_factor %.9g, "
                "inscribed radius %.9g\n"
                "image: %s\nmode: scale\nresolution: %.9g\norigin: [%.9g, %.9g, 0.0]\n"
                "negate: 0\noccupied_thresh: 0.99\nfree_thresh: 0.0\n",
                c.params.inflation_radius, c.params.cost_scaling_factor, c.params.inscribed_radius,
                image.c_str(), c.resolution, c.origin_u, c.origin_v);
  return b;
}

void write_costmap(const Costmap& c, const std::filesystem::path& yaml_path,
                   const std::vector<std::filesystem::path>& inputs) {
  std::filesystem::path pgm = yaml_path;
  pgm.replace_extension(".pgm");
  io::ensure_not_input(yaml_path, inputs);
  io::ensure_not_input(pgm, inputs);
  io::write_file_atomic(pgm, costmap_pgm(c));
  io::write_file_atomic(yaml_path, costmap_yaml(c, pgm.filename().string()));
}

}  // namespace slampost::octo
