// The 3D Euclidean distance field of an octree (esdf.hpp).
#include "slampost/octomap/esdf.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::octo {

void squared_distance_1d(double* f, std::size_t n, std::size_t stride, std::vector<double>& tmp) {
  // Felzenszwalb and Huttenlocher's algorithm over the finite samples only (sites v, with the
  // boundaries z between their parabolas).
  tmp.resize(3 * n + 1);
  double* v = tmp.data();
  double* z = v + n;
  double* fv = z + n + 1;
  std::size_t k = 0;
  bool any = false;
  for (std::size_t q = 0; q < n; ++q) {
    const double fq = f[q * stride];
    if (!std::isfinite(fq)) continue;
    const double qd = static_cast<double>(q);
    if (!any) {
      v[0] = qd, fv[0] = fq, z[0] = -HUGE_VAL, z[1] = HUGE_VAL;
      any = true;
      continue;
    }
    // z[0] is -infinity, so the loop stops at k = 0 at the latest.
    double s = ((fq + qd * qd) - (fv[k] + v[k] * v[k])) / (2 * qd - 2 * v[k]);
    while (s <= z[k]) {
      --k;
      s = ((fq + qd * qd) - (fv[k] + v[k] * v[k])) / (2 * qd - 2 * v[k]);
    }
    ++k;
    v[k] = qd, fv[k] = fq, z[k] = s, z[k + 1] = HUGE_VAL;
  }
  if (!any) {
    for (std::size_t q = 0; q < n; ++q) f[q * stride] = HUGE_VAL;
    return;
  }
  std::size_t j = 0;
  for (std::size_t q = 0; q < n; ++q) {
    const double qd = static_cast<double>(q);
    while (z[j + 1] < qd) ++j;
    f[q * stride] = (qd - v[j]) * (qd - v[j]) + fv[j];
  }
}

double Esdf::at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d c = (p - origin) / resolution;
  if ((c.array() < 0).any()) return HUGE_VAL;
  const auto i = static_cast<std::size_t>(c.x()), j = static_cast<std::size_t>(c.y()),
             k = static_cast<std::size_t>(c.z());
  if (i >= nx || j >= ny || k >= nz) return HUGE_VAL;
  return at(i, j, k);
}

Esdf compute_esdf(const OccupancyMap& map, const EsdfParams& p) {
  Esdf e;
  e.resolution = map.resolution();
  const double res = e.resolution;
  // The key box: the given box, else the known leaves'.
  long lo[3], hi[3];
  if ((p.lo.array() <= p.hi.array()).all()) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = static_cast<long>(std::floor(p.lo[a] / res)) + 32768;
      hi[a] = static_cast<long>(std::floor(p.hi[a] / res)) + 32768;
    }
  } else {
    for (int a = 0; a < 3; ++a) lo[a] = 65536, hi[a] = -1;
    map.for_each_leaf([&](const Leaf& l) {
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min<long>(lo[a], l.key[a]);
        hi[a] = std::max<long>(hi[a], l.key[a] + l.span - 1);
      }
    });
    if (hi[0] < lo[0]) return e;  // an empty octree
  }
  for (int a = 0; a < 3; ++a)
    lo[a] = std::clamp(lo[a], 0L, 65535L), hi[a] = std::clamp(hi[a], 0L, 65535L);
  e.nx = static_cast<std::size_t>(hi[0] - lo[0] + 1);
  e.ny = static_cast<std::size_t>(hi[1] - lo[1] + 1);
  e.nz = static_cast<std::size_t>(hi[2] - lo[2] + 1);
  const double cells =
      static_cast<double>(e.nx) * static_cast<double>(e.ny) * static_cast<double>(e.nz);
  if (cells > static_cast<double>(p.max_cells)) {
    char b[320];
    std::snprintf(b, sizeof b,
                  "the ESDF would be %zu x %zu x %zu cells of %g (%.3g GB of floats), more than "
                  "the limit of %zu cells: give a coarser --resolution, or leave it out "
                  "(--no-esdf)",
                  e.nx, e.ny, e.nz, res, cells * 4e-9, p.max_cells);
    throw ParameterError(b);
  }
  for (int a = 0; a < 3; ++a) e.origin[a] = static_cast<double>(lo[a] - 32768) * res;
  const std::size_t n = e.nx * e.ny * e.nz;
  std::vector<double> d(n, HUGE_VAL);
  const Eigen::Vector3d blo = e.origin,
                        bhi = e.origin +
                              res * Eigen::Vector3d(double(e.nx), double(e.ny), double(e.nz));
  map.for_each_leaf(blo, bhi, [&](const Leaf& l) {
    if (!l.occupied) return;
    for (unsigned dz = 0; dz < l.span; ++dz)
      for (unsigned dy = 0; dy < l.span; ++dy)
        for (unsigned dx = 0; dx < l.span; ++dx) {
          const long x = l.key[0] + dx - lo[0], y = l.key[1] + dy - lo[1],
                     z = l.key[2] + dz - lo[2];
          if (x < 0 || y < 0 || z < 0 || x >= long(e.nx) || y >= long(e.ny) || z >= long(e.nz))
            continue;
          d[static_cast<std::size_t>(x) +
            e.nx * (static_cast<std::size_t>(y) + e.ny * static_cast<std::size_t>(z))] = 0;
        }
  });
  e.occupied = static_cast<std::size_t>(std::count(d.begin(), d.end(), 0.0));
  std::vector<double> tmp;
  for (std::size_t k = 0; k < e.nz; ++k)
    for (std::size_t j = 0; j < e.ny; ++j)
      squared_distance_1d(&d[e.nx * (j + e.ny * k)], e.nx, 1, tmp);
  for (std::size_t k = 0; k < e.nz; ++k)
    for (std::size_t i = 0; i < e.nx; ++i)
      squared_distance_1d(&d[i + e.nx * e.ny * k], e.ny, e.nx, tmp);
  for (std::size_t j = 0; j < e.ny; ++j)
    for (std::size_t i = 0; i < e.nx; ++i)
      squared_distance_1d(&d[i + e.nx * j], e.nz, e.nx * e.ny, tmp);
  e.distance.resize(n);
  for (std::size_t q = 0; q < n; ++q)
    e.distance[q] = std::isfinite(d[q]) ? static_cast<float>(std::sqrt(d[q]) * res)
                                        : std::numeric_limits<float>::infinity();
  return e;
}

namespace {
template <class T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // little-endian hosts (x86-64, arm64), as the file
  s.append(b, sizeof(T));
}
}  // namespace

std::string esdf_bytes(const Esdf& e) {
  std::string s = "SLPESDF1";
  s.reserve(8 + 8 * 7 + 4 * e.distance.size());
  put<std::uint64_t>(s, e.nx);
  put<std::uint64_t>(s, e.ny);
  put<std::uint64_t>(s, e.nz);
  put<double>(s, e.resolution);
  for (int a = 0; a < 3; ++a) put<double>(s, e.origin[a]);
  const std::size_t at = s.size();
  s.resize(at + 4 * e.distance.size());
  if (!e.distance.empty()) std::memcpy(&s[at], e.distance.data(), 4 * e.distance.size());
  return s;
}

void write_esdf(const Esdf& e, const std::filesystem::path& path,
                const std::vector<std::filesystem::path>& inputs) {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, esdf_bytes(e));
}

Esdf parse_esdf(std::string_view b, std::string_view source) {
  const std::string src(source);
  constexpr std::size_t header = 8 + 8 * 3 + 8 * 4;
  if (b.size() < header || b.substr(0, 8) != "SLPESDF1")
    throw InputError(src + ": not a slampost ESDF (no SLPESDF1 header)");
  Esdf e;
  std::uint64_t n[3];
  std::memcpy(n, b.data() + 8, sizeof n);
  double d[4];
  std::memcpy(d, b.data() + 32, sizeof d);
  e.nx = n[0], e.ny = n[1], e.nz = n[2];
  e.resolution = d[0];
  e.origin = Eigen::Vector3d(d[1], d[2], d[3]);
  if (!(e.resolution > 0) || !std::isfinite(e.resolution))
    throw InputError(src + ": ESDF resolution is not a number > 0");
  const double cells = double(n[0]) * double(n[1]) * double(n[2]);
  if (cells * 4 != double(b.size() - header))
    throw InputError(src + ": ESDF of " + std::to_string(n[0]) + " x " + std::to_string(n[1]) +
                     " x " + std::to_string(n[2]) + " cells needs " + std::to_string(cells * 4) +
                     " bytes of data, the file has " + std::to_string(b.size() - header));
  e.distance.resize(static_cast<std::size_t>(cells));
  if (!e.distance.empty()) std::memcpy(e.distance.data(), b.data() + header, 4 * e.distance.size());
  for (const float v : e.distance) e.occupied += v == 0.0f;
  return e;
}

Esdf read_esdf(const std::filesystem::path& path) {
  return parse_esdf(io::read_file(path), path.string());
}

}  // namespace slampost::octo
