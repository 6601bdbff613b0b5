// The minimum s-t cut of Labatut's graph (Boost.Graph's boykov_kolmogorov_max_flow): the
// source side is free space, the sink side solid.
#include <boost/graph/boykov_kolmogorov_max_flow.hpp>
#include <boost/graph/compressed_sparse_row_graph.hpp>
#include <boost/property_map/property_map.hpp>
#include <cmath>
#include <utility>

#include "detail.hpp"

namespace slampost::mesh::detail {
namespace {

using Graph =
    boost::compressed_sparse_row_graph<boost::directedS, boost::no_property, boost::no_property,
                                       boost::no_property, std::uint32_t, std::uint32_t>;
using Edge = boost::graph_traits<Graph>::edge_descriptor;
/// Capacities in integer units of 1/kScale of a ray's vote: exact sums, the same flow for any
/// order, and no floating-point stalls in the max-flow.
using Cap = std::int64_t;
constexpr double kScale = 1024;
Cap units(double w) {
  return static_cast<Cap>(std::llround(w * kScale));
}

/// cos of the angle between the face (t, i)'s plane and t's circumsphere where they meet,
/// signed: 1 for a flat tetrahedron (a sphere tangent to the face), 0 for a sphere centred on
/// the face, negative when the centre is beyond the face.
double sphere_cos(const Tetrahedra& d, std::size_t t, std::size_t i) {
  const auto& v = d.vertex[t];
  const Eigen::Vector3d& o = d.points[v[0]];
  const Eigen::Vector3d a = d.points[v[1]] - o, b = d.points[v[2]] - o, c = d.points[v[3]] - o;
  const double det = a.dot(b.cross(c));
  const double scale = a.norm() * b.norm() * c.norm();
  if (!(std::abs(det) > 1e-12 * scale)) return 1.0;
  const Eigen::Vector3d centre = o + (a.squaredNorm() * b.cross(c) + b.squaredNorm() * c.cross(a) +
                                      c.squaredNorm() * a.cross(b)) /
                                         (2 * det);
  const double R = (centre - o).norm();
  std::array<std::uint32_t, 3> f{};
  std::size_t k = 0;
  for (std::size_t j = 0; j < 4; ++j)
    if (j != i) f[k++] = v[j];
  const Eigen::Vector3d& p0 = d.points[f[0]];
  Eigen::Vector3d n = (d.points[f[1]] - p0).cross(d.points[f[2]] - p0);
  const double nn = n.norm();
  if (!(nn > 0) || !(R > 0)) return 1.0;
  n /= nn;
  if (n.dot(d.points[v[i]] - p0) < 0) n = -n;  // towards t's own side
  return n.dot(centre - p0) / R;
}

/// Graph edges, sorted by their source vertex (CSR order): targets, capacities, reverses.
struct EdgeList {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> ends;
  std::vector<Cap> cap;
  std::vector<std::uint32_t> reverse;
};

bool seen(const Tetrahedra& d, const Votes& v, std::size_t c) {
  if (v.source[c].load(std::memory_order_relaxed) > 0) return true;
  if (d.is_outside(static_cast<std::uint32_t>(c))) {
    const std::uint32_t tf = d.outside[c - d.tets()];
    return v.outside[c - d.tets()].load(std::memory_order_relaxed) > 0 ||
           v.facet[tf].load(std::memory_order_relaxed) > 0;
  }
  for (std::size_t i = 0; i < 4; ++i) {
    if (v.facet[c * 4 + i].load(std::memory_order_relaxed) > 0) return true;
    const std::uint32_t u = d.neighbor[c][i];
    const std::uint32_t in =
        d.is_outside(u) ? v.outside[u - d.tets()].load() : v.facet[u * 4 + d.back[c][i]].load();
    if (in > 0) return true;
  }
  return false;
}

EdgeList build(const Tetrahedra& d, const Votes& v, double beta, double unseen) {
  const std::size_t T = d.tets(), C = d.cells();
  const auto S = static_cast<std::uint32_t>(C), K = static_cast<std::uint32_t>(C + 1);
  // Net terminal capacity per cell: > 0 to the source, < 0 to the sink.
  std::vector<Cap> net(C);
  std::size_t to_s = 0, to_k = 0;
  for (std::size_t c = 0; c < C; ++c) {
    const double sink = v.sink[c].load() + (seen(d, v, c) ? 0.0 : unseen);
    net[c] = units(v.source[c].load() - sink);
    to_s += net[c] > 0;
    to_k += net[c] < 0;
  }
  // Per vertex, its edge count, then offsets; edge slots filled in order.
  std::vector<std::uint32_t> off(C + 3, 0);
  for (std::size_t c = 0; c < C; ++c) off[c + 1] = (c < T ? 4 : 1) + (net[c] != 0 ? 1 : 0);
  off[S + 1] = static_cast<std::uint32_t>(to_s);
  off[K + 1] = static_cast<std::uint32_t>(to_k);
  for (std::size_t i = 0; i + 1 < off.size(); ++i) off[i + 1] += off[i];
  EdgeList e;
  const std::size_t E = off[C + 2];
  e.ends.resize(E);
  e.cap.assign(E, 0);
  e.reverse.resize(E);
  std::vector<std::uint32_t> at(off.begin(), off.end() - 1);
  auto put = [&](std::uint32_t from, std::uint32_t to, Cap cap) {
    const std::uint32_t k = at[from]++;
    e.ends[k] = {from, to};
    e.cap[k] = cap;
    return k;
  };
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      double q = 0;  // hull faces: no quality cost
      if (!d.is_outside(u))
        q = beta * (1 - std::min(sphere_cos(d, t, i), sphere_cos(d, u, d.back[t][i])));
      put(static_cast<std::uint32_t>(t), u, units(v.facet[t * 4 + i].load() + q));
    }
  for (std::size_t l = 0; l < d.outside.size(); ++l)
    put(static_cast<std::uint32_t>(T + l), d.outside[l] / 4, units(v.outside[l].load()));
  for (std::size_t c = 0; c < C; ++c) {
    if (net[c] == 0) continue;
    const auto cc = static_cast<std::uint32_t>(c);
    const std::uint32_t a = net[c] > 0 ? put(S, cc, net[c]) : put(cc, K, -net[c]);
    const std::uint32_t b = net[c] > 0 ? put(cc, S, 0) : put(K, cc, 0);
    e.reverse[a] = b;
    e.reverse[b] = a;
  }
  // Face edges: the reverse of t -> u through face i is u -> t through u's face back[t][i].
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      const std::uint32_t k = off[t] + static_cast<std::uint32_t>(i);
      if (d.is_outside(u)) {
        e.reverse[k] = off[u];
        e.reverse[off[u]] = k;
      } else {
        e.reverse[k] = off[u] + d.back[t][i];
      }
    }
  return e;
}

}  // namespace

std::vector<std::uint8_t> cut(const Tetrahedra& d, const Votes& v, double quality_weight,
                              double unseen_weight) {
  const std::size_t C = d.cells(), V = C + 2;
  EdgeList e = build(d, v, quality_weight, unseen_weight);
  Graph g(boost::edges_are_sorted, e.ends.begin(), e.ends.end(), V);
  e.ends = {};
  const std::size_t E = e.cap.size();
  std::vector<Edge> rev(E);
  // The reverse of edge k starts at k's target.
  for (std::size_t k = 0; k < E; ++k) rev[k] = Edge(g.m_forward.m_column[k], e.reverse[k]);
  e.reverse = {};
  std::vector<Cap> residual(E);
  std::vector<Edge> pred(V);
  std::vector<boost::default_color_type> color(V);
  std::vector<long> dist(V);
  const auto eidx = get(boost::edge_index, g);
  const auto vidx = get(boost::vertex_index, g);
  boost::boykov_kolmogorov_max_flow(g, boost::make_iterator_property_map(e.cap.begin(), eidx),
                                    boost::make_iterator_property_map(residual.begin(), eidx),
                                    boost::make_iterator_property_map(rev.begin(), eidx),
                                    boost::make_iterator_property_map(pred.begin(), vidx),
                                    boost::make_iterator_property_map(color.begin(), vidx),
                                    boost::make_iterator_property_map(dist.begin(), vidx), vidx,
                                    static_cast<std::uint32_t>(C),
                                    static_cast<std::uint32_t>(C + 1));
  std::vector<std::uint8_t> free(C);
  for (std::size_t c = 0; c < C; ++c) free[c] = color[c] == boost::black_color;
  return free;
}

}  // namespace slampost::mesh::detail
