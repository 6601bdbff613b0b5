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

}  // namespace slampost::octo
