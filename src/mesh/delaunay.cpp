// The Delaunay tetrahedralisation: Qhull's reentrant C library (libqhull_r), 'd Qbb Qt Qz'.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "detail.hpp"
#include "slampost/core/error.hpp"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace slampost::mesh::detail {
namespace {

/// Qhull's messages go to a memory stream (the library never prints).
class MessageStream {
 public:
  MessageStream() : file_(open_memstream(&buf_, &len_)) {}
  ~MessageStream() {
    if (file_) std::fclose(file_);
    std::free(buf_);
  }
  MessageStream(const MessageStream&) = delete;
  MessageStream& operator=(const MessageStream&) = delete;
  FILE* file() const { return file_; }
  /// The first line Qhull wrote ("QH6154 qhull precision error: ...").
  std::string first_line() {
    if (file_) std::fflush(file_);
    std::string s = buf_ ? std::string(buf_, len_) : std::string();
    const std::size_t start = s.find("QH");
    if (start != std::string::npos) s = s.substr(start);
    return s.substr(0, s.find('\n'));
  }

 private:
  char* buf_ = nullptr;
  std::size_t len_ = 0;
  FILE* file_ = nullptr;
};

/// Qhull's state, freed on every path.
struct Qhull {
  qhT qh_qh;
  qhT* qh = &qh_qh;
  explicit Qhull(FILE* err) { qh_zero(qh, err); }
  ~Qhull() {
    qh_freeqhull(qh, !qh_ALL);
    int curlong = 0, totlong = 0;
    qh_memfreeshort(qh, &curlong, &totlong);
  }
  Qhull(const Qhull&) = delete;
  Qhull& operator=(const Qhull&) = delete;
};

/// The lower-Delaunay facets of a finished Qhull run as tetrahedra; neighbours (finite ones)
/// matched by their shared vertices, so no ordering convention of Qhull is relied on.
void collect(qhT* qh, std::size_t n, Tetrahedra& d) {
  std::vector<std::uint32_t> index(static_cast<std::size_t>(qh->facet_id), UINT32_MAX);
  std::vector<facetT*> facets;
  for (facetT* f = qh->facet_list; f && f->next; f = f->next) {
    if (f->upperdelaunay || qh_setsize(qh, f->vertices) != 4) continue;
    std::array<std::uint32_t, 4> v{};
    bool ok = true;
    for (int i = 0; i < 4; ++i) {
      const auto* vx = static_cast<vertexT*>(SETelem_(f->vertices, i));
      const int id = qh_pointid(qh, vx->point);
      ok = ok && id >= 0 && static_cast<std::size_t>(id) < n;
      v[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(id);
    }
    if (!ok) continue;
    index[f->id] = static_cast<std::uint32_t>(facets.size());
    facets.push_back(f);
    d.vertex.push_back(v);
  }
  const std::size_t T = facets.size();
  d.neighbor.assign(T, {UINT32_MAX, UINT32_MAX, UINT32_MAX, UINT32_MAX});
  for (std::size_t t = 0; t < T; ++t) {
    const int nn = qh_setsize(qh, facets[t]->neighbors);
    for (int k = 0; k < nn; ++k) {
      const auto* nb = static_cast<facetT*>(SETelem_(facets[t]->neighbors, k));
      const std::uint32_t u = nb->id < index.size() ? index[nb->id] : UINT32_MAX;
      if (u == UINT32_MAX) continue;
      // The face shared with u is opposite t's one vertex that u lacks.
      const auto& a = d.vertex[t];
      const auto& b = d.vertex[u];
      int missing = -1, count = 0;
      for (int i = 0; i < 4; ++i)
        if (std::find(b.begin(), b.end(), a[static_cast<std::size_t>(i)]) == b.end()) {
          missing = i;
          ++count;
        }
      if (count == 1) d.neighbor[t][static_cast<std::size_t>(missing)] = u;
    }
  }
}

/// Back indices, outside cells and the incidence lists.
void finish(std::size_t n, Tetrahedra& d) {
  const std::size_t T = d.tets();
  // A neighbour that does not list t back (a degenerate configuration) is dropped on both
  // sides: that face becomes a hull face.
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      if (u == UINT32_MAX) continue;
      const auto& nu = d.neighbor[u];
      if (std::count(nu.begin(), nu.end(), static_cast<std::uint32_t>(t)) != 1)
        d.neighbor[t][i] = UINT32_MAX;
    }
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      if (u == UINT32_MAX) continue;
      auto& nu = d.neighbor[u];
      if (std::find(nu.begin(), nu.end(), static_cast<std::uint32_t>(t)) == nu.end())
        d.neighbor[t][i] = UINT32_MAX;
    }
  d.back.assign(T, {0, 0, 0, 0});
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      if (u == UINT32_MAX) {
        d.neighbor[t][i] = static_cast<std::uint32_t>(T + d.outside.size());
        d.outside.push_back(static_cast<std::uint32_t>(t * 4 + i));
        continue;
      }
      for (std::uint8_t j = 0; j < 4; ++j)
        if (d.neighbor[u][j] == t) d.back[t][i] = j;
    }
  d.incident_offsets.assign(n + 1, 0);
  for (const auto& v : d.vertex)
    for (const std::uint32_t p : v) ++d.incident_offsets[p + 1];
  for (std::size_t i = 0; i < n; ++i) d.incident_offsets[i + 1] += d.incident_offsets[i];
  d.incident.resize(d.incident_offsets[n]);
  std::vector<std::uint32_t> fill(d.incident_offsets.begin(), d.incident_offsets.end() - 1);
  for (std::size_t t = 0; t < T; ++t)
    for (const std::uint32_t p : d.vertex[t]) d.incident[fill[p]++] = static_cast<std::uint32_t>(t);
}

}  // namespace

Tetrahedra delaunay(std::vector<Eigen::Vector3d> points) {
  const std::size_t n = points.size();
  std::vector<coordT> coords(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) coords[3 * i + static_cast<std::size_t>(k)] = points[i][k];
  Tetrahedra d;
  {
    MessageStream err;
    Qhull q(err.file());
    char options[] = "qhull d Qbb Qt Qz";
    const int rc = qh_new_qhull(q.qh, 3, static_cast<int>(n), coords.data(), False, options,
                                nullptr, err.file());
    if (rc != 0)
      throw InputError("mesh: the Delaunay tetrahedralisation (Qhull) of " + std::to_string(n) +
                       " points failed: " + err.first_line() +
                       " (coplanar or nearly coplanar points?)");
    collect(q.qh, n, d);
  }
  coords = {};
  if (d.tets() == 0)
    throw InputError("mesh: the Delaunay tetrahedralisation of " + std::to_string(n) +
                     " points has no tetrahedra (coplanar points?)");
  finish(n, d);
  d.points = std::move(points);
  return d;
}

}  // namespace slampost::mesh::detail
