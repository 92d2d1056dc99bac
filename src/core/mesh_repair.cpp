#include "sculptor/core/mesh_repair.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <set>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

// Hand-written rather than borrowed: no mesh-repair library is among the Debian packages of
// DESIGN.md §6 (CGAL is not in the list; libigl, geogram and PyMeshFix are not packaged), and
// the steps needed here are small.
namespace sculptor {

namespace {

using Tri = std::array<int, 3>;
using Index = std::size_t;

// Working copy of the mesh: triangles that can be removed or appended, vertices that can be
// duplicated; vertex_source / face_source tie every row to the input for the attributes.
struct Work {
  Eigen::MatrixX3d V;
  std::vector<int> vertex_source;  // input vertex each working vertex stands for
  std::vector<Tri> F, F_uv, F_n;   // F_uv / F_n empty when the mesh has no corner indices
  std::vector<int> face_source;    // input triangle of each row, -1 for a hole fill
  std::vector<bool> flipped;       // winding turned against the input
};

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

// Every undirected edge with the triangles on it (sorted by edge, then triangle); edges with
// both ends on one vertex are left out.
class EdgeFaces {
 public:
  explicit EdgeFaces(const std::vector<Tri>& F) {
    items_.reserve(3 * F.size());
    for (Index f = 0; f < F.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = F[f][k], b = F[f][(k + 1) % 3];
        if (a != b) items_.emplace_back(edge_key(a, b), static_cast<int>(f));
      }
    std::sort(items_.begin(), items_.end());
  }
  // The triangles on edge (a, b), as a range of faces().
  std::pair<Index, Index> range(int a, int b) const {
    const std::uint64_t key = edge_key(a, b);
    const auto lo = std::lower_bound(items_.begin(), items_.end(), std::pair{key, -1});
    auto hi = lo;
    while (hi != items_.end() && hi->first == key) ++hi;
    return {static_cast<Index>(lo - items_.begin()), static_cast<Index>(hi - items_.begin())};
  }
  int face(Index i) const { return items_[i].second; }
  // The two vertices of the edge of item i, smaller first.
  std::pair<int, int> ends(Index i) const {
    return {static_cast<int>(items_[i].first >> 32),
            static_cast<int>(items_[i].first & 0xffffffffu)};
  }
  // Calls fn(first, last) for the run of every edge.
  template <typename Fn>
  void for_each_edge(Fn fn) const {
    for (Index i = 0; i < items_.size();) {
      Index j = i + 1;
      while (j < items_.size() && items_[j].first == items_[i].first) ++j;
      fn(i, j);
      i = j;
    }
  }

 private:
  std::vector<std::pair<std::uint64_t, int>> items_;
};

bool has_directed_edge(const Tri& t, int a, int b) {
  for (int k = 0; k < 3; ++k)
    if (t[k] == a && t[(k + 1) % 3] == b) return true;
  return false;
}

Tri sorted(Tri t) {
  std::sort(t.begin(), t.end());
  return t;
}

Eigen::MatrixX3i to_matrix(const std::vector<Tri>& F) {
  Eigen::MatrixX3i M(static_cast<Eigen::Index>(F.size()), 3);
  for (Index f = 0; f < F.size(); ++f)
    for (int k = 0; k < 3; ++k) M(static_cast<Eigen::Index>(f), k) = F[f][k];
  return M;
}

std::vector<Tri> to_rows(const Eigen::MatrixX3i& M) {
  std::vector<Tri> F(static_cast<Index>(M.rows()));
  for (Index f = 0; f < F.size(); ++f)
    for (int k = 0; k < 3; ++k) F[f][k] = M(static_cast<Eigen::Index>(f), k);
  return F;
}

double triangle_area(const Eigen::MatrixX3d& V, const Tri& t) {
  const Eigen::Vector3d a = V.row(t[0]), b = V.row(t[1]), c = V.row(t[2]);
  return 0.5 * (b - a).cross(c - a).norm();
}

// Keeps the triangles with keep[f], in order, with their per-row data.
void keep_faces(Work& w, const std::vector<bool>& keep) {
  Index n = 0;
  for (Index f = 0; f < w.F.size(); ++f) {
    if (!keep[f]) continue;
    w.F[n] = w.F[f];
    if (!w.F_uv.empty()) w.F_uv[n] = w.F_uv[f];
    if (!w.F_n.empty()) w.F_n[n] = w.F_n[f];
    w.face_source[n] = w.face_source[f];
    w.flipped[n] = w.flipped[f];
    ++n;
  }
  w.F.resize(n);
  if (!w.F_uv.empty()) w.F_uv.resize(n);
  if (!w.F_n.empty()) w.F_n.resize(n);
  w.face_source.resize(n);
  w.flipped.resize(n);
}

void check_input(const TriMesh& mesh) {
  const Eigen::Index nv = mesh.V.rows(), nf = mesh.F.rows();
  SCULPTOR_CHECK(mesh.V.allFinite(), InvalidArgument,
                 "repair_mesh: V holds a non-finite coordinate, expected finite positions");
  SCULPTOR_CHECK(nf == 0 || (mesh.F.minCoeff() >= 0 && mesh.F.maxCoeff() < nv), InvalidArgument,
                 "repair_mesh: F holds indices {}..{}, expected 0..{} (rows of V)",
                 nf ? mesh.F.minCoeff() : 0, nf ? mesh.F.maxCoeff() : 0, nv - 1);
  auto check_corners = [&](const Eigen::MatrixX3i& corners, Eigen::Index attr_rows,
                           const char* attr, const char* field) {
    if (corners.rows() == 0) {
      SCULPTOR_CHECK(attr_rows == 0 || attr_rows == nv, InvalidArgument,
                     "repair_mesh: {} has {} rows and {} is empty, expected {} (one per vertex)",
                     attr, attr_rows, field, nv);
      return;
    }
    SCULPTOR_CHECK(corners.rows() == nf, InvalidArgument,
                   "repair_mesh: {} has {} rows, expected {} (rows of F)", field, corners.rows(),
                   nf);
    SCULPTOR_CHECK(corners.minCoeff() >= 0 && corners.maxCoeff() < attr_rows, InvalidArgument,
                   "repair_mesh: {} holds indices {}..{}, expected 0..{} (rows of {})", field,
                   corners.minCoeff(), corners.maxCoeff(), attr_rows - 1, attr);
  };
  check_corners(mesh.F_uv, mesh.UV.rows(), "UV", "F_uv");
  check_corners(mesh.F_n, mesh.N.rows(), "N", "F_n");
  SCULPTOR_CHECK(mesh.colors.rows() == 0 || mesh.colors.rows() == nv, InvalidArgument,
                 "repair_mesh: colors has {} rows, expected {} (one per vertex)",
                 mesh.colors.rows(), nv);
  for (const auto& [name, values] : mesh.vertex_scalars) {
    SCULPTOR_CHECK(values.size() == nv, InvalidArgument,
                   "repair_mesh: vertex scalar '{}' has {} values, expected {} (one per vertex)",
                   name, values.size(), nv);
  }
}

// Welds every vertex into the first earlier vertex within tol (a hash grid of cell tol, so
// only the 27 cells around a vertex are searched). Returns the representative of each vertex.
std::vector<int> weld_vertices(const Eigen::MatrixX3d& V, double tol) {
  std::vector<int> rep(static_cast<Index>(V.rows()));
  std::iota(rep.begin(), rep.end(), 0);
  if (!(tol > 0)) return rep;
  using Cell = std::array<long long, 3>;
  struct CellHash {
    std::size_t operator()(const Cell& c) const {
      return static_cast<std::size_t>(c[0] * 73856093LL ^ c[1] * 19349663LL ^ c[2] * 83492791LL);
    }
  };
  std::unordered_map<Cell, std::vector<int>, CellHash> grid;
  for (int i = 0; i < V.rows(); ++i) {
    Cell c;
    for (int d = 0; d < 3; ++d) c[d] = std::llround(std::floor(V(i, d) / tol));
    int best = -1;
    for (long long dx = -1; dx <= 1; ++dx)
      for (long long dy = -1; dy <= 1; ++dy)
        for (long long dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (int j : it->second)
            if ((V.row(i) - V.row(j)).norm() <= tol && (best < 0 || j < best)) best = j;
        }
    if (best >= 0) {
      rep[i] = best;
    } else {
      grid[c].push_back(i);
    }
  }
  return rep;
}

// Removes repeated-index and (near-)zero-area triangles, then repeats of a triangle's vertex set.
void remove_degenerate_faces(Work& w, double min_area, MeshRepairReport& r) {
  std::vector<bool> keep(w.F.size(), true);
  std::set<Tri> seen;
  for (Index f = 0; f < w.F.size(); ++f) {
    const Tri& t = w.F[f];
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0] || triangle_area(w.V, t) <= min_area) {
      keep[f] = false;
      ++r.degenerate_removed;
    } else if (!seen.insert(sorted(t)).second) {
      keep[f] = false;
      ++r.duplicate_faces_removed;
    }
  }
  keep_faces(w, keep);
}

// Drops, from every edge with more than two triangles, dangling flaps (triangles none of whose
// edges has exactly two triangles: a fin, or a triangle folded onto its neighbours) until two
// are left, later triangles first; rounds repeat while a drop changes the counts.
void drop_dangling_faces(Work& w, MeshRepairReport& r) {
  for (;;) {
    const EdgeFaces edges(w.F);
    auto dangling = [&](int f) {
      const Tri& t = w.F[f];
      for (int k = 0; k < 3; ++k) {
        const auto [lo, hi] = edges.range(t[k], t[(k + 1) % 3]);
        if (hi - lo == 2) return false;
      }
      return true;
    };
    std::vector<bool> keep(w.F.size(), true);
    bool dropped = false;
    edges.for_each_edge([&](Index lo, Index hi) {
      if (hi - lo <= 2) return;
      Index alive = 0;
      for (Index i = lo; i < hi; ++i) alive += keep[edges.face(i)] ? 1 : 0;
      for (Index i = hi; i-- > lo && alive > 2;) {
        const int f = edges.face(i);
        if (!keep[f] || !dangling(f)) continue;
        keep[f] = false;
        --alive;
        dropped = true;
        ++r.nonmanifold_faces_dropped;
      }
    });
    if (!dropped) return;
    keep_faces(w, keep);
  }
}

// Splits the end vertices of edges with more than two triangles into one copy per fan of
// triangles joined across two-triangle edges (fans read from the unsplit mesh, so the result
// does not depend on the order of the vertices); then drops the triangles beyond the first
// two on any edge that still has more.
void split_nonmanifold(Work& w, MeshRepairReport& r) {
  const EdgeFaces edges(w.F);
  std::vector<int> ends;
  edges.for_each_edge([&](Index lo, Index hi) {
    if (hi - lo <= 2) return;
    const auto [a, b] = edges.ends(lo);
    ends.push_back(a);
    ends.push_back(b);
  });
  if (ends.empty()) return;
  std::sort(ends.begin(), ends.end());
  ends.erase(std::unique(ends.begin(), ends.end()), ends.end());

  std::unordered_map<int, std::vector<int>> around;  // triangles at each end vertex, ascending
  for (int v : ends) around[v];
  for (Index f = 0; f < w.F.size(); ++f)
    for (int v : w.F[f]) {
      const auto it = around.find(v);
      if (it != around.end() && (it->second.empty() || it->second.back() != static_cast<int>(f)))
        it->second.push_back(static_cast<int>(f));
    }

  struct Replacement {
    int face, from, to;
  };
  std::vector<Replacement> replacements;
  std::vector<int> copies_of;  // the vertex each new copy duplicates
  const int nv = static_cast<int>(w.V.rows());
  for (int a : ends) {
    const std::vector<int>& faces = around[a];
    std::vector<int> parent(faces.size());
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](int x) {
      while (parent[x] != x) x = parent[x];
      return x;
    };
    auto local = [&](int f) {
      return static_cast<int>(std::lower_bound(faces.begin(), faces.end(), f) - faces.begin());
    };
    for (Index i = 0; i < faces.size(); ++i) {
      const Tri& t = w.F[faces[i]];
      for (int b : t) {
        if (b == a) continue;
        const auto [lo, hi] = edges.range(a, b);
        if (hi - lo != 2) continue;
        const int g = edges.face(lo) == faces[i] ? edges.face(lo + 1) : edges.face(lo);
        const int x = find(static_cast<int>(i)), y = find(local(g));
        parent[std::max(x, y)] = std::min(x, y);  // the root is the first
      }
    }
    std::unordered_map<int, int> copy_of_root;  // the first fan (root 0) keeps a
    for (Index i = 0; i < faces.size(); ++i) {
      const int root = find(static_cast<int>(i));
      if (root == 0) continue;
      auto [it, fresh] = copy_of_root.try_emplace(root, nv + static_cast<int>(copies_of.size()));
      if (fresh) copies_of.push_back(a);
      replacements.push_back({faces[i], a, it->second});
    }
  }
  for (const Replacement& rep : replacements)
    for (int& v : w.F[rep.face])
      if (v == rep.from) v = rep.to;
  w.V.conservativeResize(nv + static_cast<int>(copies_of.size()), 3);
  for (Index c = 0; c < copies_of.size(); ++c) {
    w.V.row(nv + static_cast<int>(c)) = w.V.row(copies_of[c]);
    w.vertex_source.push_back(w.vertex_source[copies_of[c]]);
  }

  const EdgeFaces split(w.F);
  std::vector<bool> keep(w.F.size(), true);
  int dropped = 0;
  split.for_each_edge([&](Index lo, Index hi) {
    int kept = 0;
    for (Index i = lo; i < hi; ++i) {
      const Index f = static_cast<Index>(split.face(i));
      if (keep[f] && ++kept > 2) {
        keep[f] = false;
        ++dropped;
      }
    }
  });
  r.nonmanifold_faces_dropped += dropped;
  if (dropped > 0) keep_faces(w, keep);
}

// Removes the pieces (sharing vertices) with less than `fraction` of the total area, except
// the largest.
void remove_debris(Work& w, double fraction, MeshRepairReport& r) {
  const Eigen::MatrixX3i F = to_matrix(w.F);
  const std::vector<int> root = vertex_component_roots(F, static_cast<int>(w.V.rows()));
  const Eigen::VectorXd area = face_areas(w.V, F);
  std::unordered_map<int, double> piece_area;
  for (Index f = 0; f < w.F.size(); ++f)
    piece_area[root[w.F[f][0]]] += area(static_cast<Eigen::Index>(f));
  if (piece_area.size() < 2) return;
  double total = 0, largest_area = -1;
  int largest = -1;
  for (const auto& [piece, a] : piece_area) {
    total += a;
    if (a > largest_area || (a == largest_area && piece < largest)) {
      largest_area = a;
      largest = piece;
    }
  }
  std::vector<bool> keep(w.F.size(), true);
  std::set<int> removed;
  for (Index f = 0; f < w.F.size(); ++f) {
    const int piece = root[w.F[f][0]];
    if (piece == largest || piece_area[piece] >= fraction * total) continue;
    keep[f] = false;
    removed.insert(piece);
    ++r.faces_removed_as_debris;
  }
  r.pieces_removed = static_cast<int>(removed.size());
  if (!removed.empty()) keep_faces(w, keep);
}

struct BoundaryLoop {
  std::vector<int> vertices;  // in walking order; edge i runs from vertices[i] to vertices[i+1]
  std::vector<int> faces;     // the triangle on edge i
};

// Walks the one-triangle edges into closed loops (an edge that leads nowhere is dropped).
std::vector<BoundaryLoop> boundary_loops(const std::vector<Tri>& F) {
  const EdgeFaces edges(F);
  struct Edge {
    int a, b, face;
  };
  std::vector<Edge> boundary;
  edges.for_each_edge([&](Index lo, Index hi) {
    if (hi - lo != 1) return;
    const auto [a, b] = edges.ends(lo);
    boundary.push_back({a, b, edges.face(lo)});
  });
  std::unordered_map<int, std::vector<int>> at;
  for (Index e = 0; e < boundary.size(); ++e) {
    at[boundary[e].a].push_back(static_cast<int>(e));
    at[boundary[e].b].push_back(static_cast<int>(e));
  }
  std::vector<bool> used(boundary.size(), false);
  std::vector<BoundaryLoop> loops;
  for (Index e0 = 0; e0 < boundary.size(); ++e0) {
    if (used[e0]) continue;
    used[e0] = true;
    BoundaryLoop loop{{boundary[e0].a}, {boundary[e0].face}};
    int cur = boundary[e0].b;
    bool closed = true;
    while (cur != boundary[e0].a) {
      int next = -1;
      for (int e : at[cur])
        if (!used[e]) {
          next = e;
          break;
        }
      if (next < 0) {
        closed = false;
        break;
      }
      used[next] = true;
      const Edge& ne = boundary[next];
      loop.vertices.push_back(cur);
      loop.faces.push_back(ne.face);
      cur = ne.a == cur ? ne.b : ne.a;
    }
    if (closed) loops.push_back(std::move(loop));
  }
  return loops;
}

bool diameter_below(const Eigen::MatrixX3d& V, const std::vector<int>& loop, double limit) {
  for (Index i = 0; i < loop.size(); ++i)
    for (Index j = i + 1; j < loop.size(); ++j)
      if ((V.row(loop[i]) - V.row(loop[j])).norm() >= limit) return false;
  return true;
}

double smallest_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
  auto angle = [](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    return std::atan2(u.cross(v).norm(), u.dot(v));
  };
  return std::min({angle(b - a, c - a), angle(a - b, c - b), angle(a - c, b - c)});
}

// Ear clipping of a closed polygon projected on its Newell plane; among the valid ears
// (convex, no other polygon vertex inside) the one with the largest smallest angle is cut
// first. Triangles are positions in P, wound like P; empty when the projection has no ear.
std::vector<Tri> ear_clip(const std::vector<Eigen::Vector3d>& P) {
  const Index m = P.size();
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (Index i = 0; i < m; ++i) n += P[i].cross(P[(i + 1) % m]);
  if (!(n.norm() > 0)) return {};
  n.normalize();
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  std::vector<Eigen::Vector2d> q(m);
  for (Index i = 0; i < m; ++i) q[i] = {P[i].dot(e1), P[i].dot(e2)};
  auto cross2 = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
    return u.x() * v.y() - u.y() * v.x();
  };
  std::vector<int> ring(m);
  std::iota(ring.begin(), ring.end(), 0);
  std::vector<Tri> out;
  while (ring.size() > 3) {
    const Index k = ring.size();
    Index best = k;
    double best_score = -1;
    for (Index i = 0; i < k; ++i) {
      const Index ia = static_cast<Index>(ring[(i + k - 1) % k]);
      const Index ib = static_cast<Index>(ring[i]);
      const Index ic = static_cast<Index>(ring[(i + 1) % k]);
      const Eigen::Vector2d &a = q[ia], &b = q[ib], &c = q[ic];
      if (cross2(b - a, c - b) <= 0) continue;
      bool empty = true;
      for (int j : ring) {
        const Index ij = static_cast<Index>(j);
        if (ij == ia || ij == ib || ij == ic) continue;
        const Eigen::Vector2d& p = q[ij];
        if (cross2(b - a, p - a) >= 0 && cross2(c - b, p - b) >= 0 && cross2(a - c, p - c) >= 0) {
          empty = false;
          break;
        }
      }
      if (!empty) continue;
      const double score = smallest_angle(P[ia], P[ib], P[ic]);
      if (score > best_score) {
        best_score = score;
        best = i;
      }
    }
    if (best == k) return {};
    out.push_back({ring[(best + k - 1) % k], ring[best], ring[(best + 1) % k]});
    ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(best));
  }
  out.push_back({ring[0], ring[1], ring[2]});
  return out;
}

// The mesh's edges and triangles, a (triangle, corner) at every vertex and the area of every
// piece, for checking and attributing hole fills.
struct FillContext {
  std::unordered_set<std::uint64_t> edges;
  std::set<Tri> faces;
  std::vector<std::pair<int, int>> corner_of;
  std::vector<int> piece;                // root of every vertex's piece
  std::unordered_map<int, double> area;  // by piece root
};

FillContext fill_context(const Work& w) {
  FillContext c;
  c.corner_of.assign(static_cast<Index>(w.V.rows()), {-1, -1});
  for (Index f = 0; f < w.F.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = w.F[f][k];
      c.edges.insert(edge_key(a, w.F[f][(k + 1) % 3]));
      if (c.corner_of[a].first < 0) c.corner_of[a] = {static_cast<int>(f), k};
    }
    c.faces.insert(sorted(w.F[f]));
  }
  c.piece = vertex_component_roots(to_matrix(w.F), static_cast<int>(w.V.rows()));
  for (const Tri& t : w.F) c.area[c.piece[t[0]]] += triangle_area(w.V, t);
  return c;
}

// The triangles that close `loop`, wound against the loop's triangles (their majority, so
// that an inconsistently wound neighbourhood still gets one answer; orientation fixes the
// rest); empty when the loop should stay open: no ear, a triangle of less than min_area, a
// diagonal or triangle the mesh already has, or a fill with half its piece's area or more (the
// loop is a loose flap's rim, and filling it would make a zero-volume double sheet).
std::vector<Tri> close_loop(const Work& w, const BoundaryLoop& loop, double min_area,
                            const FillContext& c) {
  std::vector<int> poly = loop.vertices;
  const Index m = poly.size();
  int votes = 0;  // > 0: the triangles run along the walk, so the fill must run against it
  for (Index i = 0; i < m; ++i)
    votes += has_directed_edge(w.F[loop.faces[i]], poly[i], poly[(i + 1) % m]) ? 1 : -1;
  if (votes > 0) std::reverse(poly.begin(), poly.end());
  std::vector<Eigen::Vector3d> P(m);
  for (Index i = 0; i < m; ++i) P[i] = w.V.row(poly[i]);
  std::vector<Tri> fill = ear_clip(P);
  std::unordered_set<std::uint64_t> loop_edges;
  for (Index i = 0; i < m; ++i) loop_edges.insert(edge_key(poly[i], poly[(i + 1) % m]));
  double fill_area = 0;
  for (Tri& t : fill) {
    for (int& v : t) v = poly[v];
    const double area = triangle_area(w.V, t);
    fill_area += area;
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0] || area <= min_area ||
        c.faces.count(sorted(t)))
      return {};
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t e = edge_key(t[k], t[(k + 1) % 3]);
      if (!loop_edges.count(e) && c.edges.count(e)) return {};  // a diagonal must be new
    }
  }
  if (fill_area >= 0.5 * c.area.at(c.piece[poly[0]])) return {};
  return fill;
}

// Triangulates the boundary loops below max_diameter (those close_loop accepts).
void fill_holes(Work& w, double max_diameter, double min_area, MeshRepairReport& r) {
  const std::vector<BoundaryLoop> loops = boundary_loops(w.F);
  FillContext c;
  bool have_context = false;
  for (const BoundaryLoop& loop : loops) {
    if (loop.vertices.size() < 3 || !diameter_below(w.V, loop.vertices, max_diameter)) continue;
    if (!have_context) {  // built once, for the first loop small enough
      c = fill_context(w);
      have_context = true;
    }
    const std::vector<Tri> fill = close_loop(w, loop, min_area, c);
    if (fill.empty()) continue;
    auto corners_from = [&](const std::vector<Tri>& corners, const Tri& t) {
      Tri out;
      for (int k = 0; k < 3; ++k) {
        const auto [f, kk] = c.corner_of[t[k]];
        out[k] = corners[f][kk];
      }
      return out;
    };
    for (const Tri& t : fill) {
      w.F.push_back(t);
      w.face_source.push_back(-1);
      w.flipped.push_back(false);
      if (!w.F_uv.empty()) w.F_uv.push_back(corners_from(w.F_uv, t));
      if (!w.F_n.empty()) w.F_n.push_back(corners_from(w.F_n, t));
      for (int k = 0; k < 3; ++k) c.edges.insert(edge_key(t[k], t[(k + 1) % 3]));
      c.faces.insert(sorted(t));
    }
    ++r.holes_filled;
  }
}

// Consistent winding per piece (triangles joined across two-triangle edges): the winding most
// of the piece's triangles already have (ties: the first triangle's), and outward (positive
// signed volume) for a closed piece.
void orient_pieces(Work& w) {
  const EdgeFaces edges(w.F);
  const Index nf = w.F.size();
  std::vector<int> piece(nf, -1);
  std::vector<bool> flip(nf, false);
  for (Index seed = 0; seed < nf; ++seed) {
    if (piece[seed] >= 0) continue;
    const int id = static_cast<int>(seed);
    std::vector<int> members{id};
    piece[seed] = id;
    bool closed = true;
    for (Index q = 0; q < members.size(); ++q) {
      const Index f = static_cast<Index>(members[q]);
      for (int k = 0; k < 3; ++k) {
        const int a = w.F[f][k], b = w.F[f][(k + 1) % 3];
        const auto [lo, hi] = edges.range(a, b);
        if (hi - lo != 2) {
          closed = false;
          continue;
        }
        const Index g = static_cast<Index>(
            edges.face(lo) == static_cast<int>(f) ? edges.face(lo + 1) : edges.face(lo));
        if (piece[g] >= 0) continue;  // a conflict here means a non-orientable piece: left
        piece[g] = id;
        flip[g] = flip[f] != has_directed_edge(w.F[g], a, b);
        members.push_back(static_cast<int>(g));
      }
    }
    const auto flips =
        std::count_if(members.begin(), members.end(), [&](int f) { return flip[f]; });
    bool invert = 2 * static_cast<Index>(flips) > members.size();
    if (closed) {
      double volume = 0;  // signed volume after the flips, times 6
      for (int f : members) {
        const Tri& t = w.F[f];
        const Eigen::Vector3d a = w.V.row(t[0]), b = w.V.row(t[1]), c = w.V.row(t[2]);
        volume += (flip[f] ? -1.0 : 1.0) * a.dot(b.cross(c));
      }
      invert = volume < 0;
    }
    if (invert)
      for (int f : members) flip[f] = !flip[f];
  }
  for (Index f = 0; f < nf; ++f) {
    if (!flip[f]) continue;
    std::swap(w.F[f][1], w.F[f][2]);
    if (!w.F_uv.empty()) std::swap(w.F_uv[f][1], w.F_uv[f][2]);
    if (!w.F_n.empty()) std::swap(w.F_n[f][1], w.F_n[f][2]);
    w.flipped[f] = !w.flipped[f];
  }
}

template <typename Matrix>
Matrix gather_rows(const Matrix& M, const std::vector<int>& rows) {
  Matrix out(static_cast<Eigen::Index>(rows.size()), M.cols());
  for (Index i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = M.row(rows[i]);
  return out;
}

// Writes the working copy back: the vertices some triangle uses (and the input's unused ones
// that were not welded away), attributes gathered from the input vertices they stand for.
void write_back(const Work& w, const std::vector<int>& rep, TriMesh& mesh) {
  const Index n_in = static_cast<Index>(mesh.V.rows());
  std::vector<bool> used(static_cast<Index>(w.V.rows()), false), used_in(n_in, false);
  for (const Tri& t : w.F)
    for (int v : t) used[v] = true;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used_in[mesh.F(f, k)] = true;
  std::vector<int> new_index(used.size(), -1), keep, source;
  for (Index v = 0; v < used.size(); ++v) {
    if (!used[v] && !(v < n_in && !used_in[v] && rep[v] == static_cast<int>(v))) continue;
    new_index[v] = static_cast<int>(keep.size());
    keep.push_back(static_cast<int>(v));
    source.push_back(w.vertex_source[v]);
  }
  const Eigen::MatrixX3d V = gather_rows(w.V, keep);
  std::vector<Tri> F = w.F;
  for (Tri& t : F)
    for (int& v : t) v = new_index[v];

  if (mesh.colors.rows() > 0) mesh.colors = gather_rows(mesh.colors, source);
  for (auto& [name, values] : mesh.vertex_scalars) {
    Eigen::VectorXd out(static_cast<Eigen::Index>(source.size()));
    for (Index i = 0; i < source.size(); ++i) out(static_cast<Eigen::Index>(i)) = values(source[i]);
    values = std::move(out);
  }
  if (mesh.F_uv.rows() > 0) {
    mesh.F_uv = to_matrix(w.F_uv);
  } else if (mesh.UV.rows() > 0) {
    mesh.UV = gather_rows(mesh.UV, source);
  }
  if (mesh.F_n.rows() > 0) {
    mesh.F_n = to_matrix(w.F_n);
  } else if (mesh.N.rows() > 0) {
    mesh.N = gather_rows(mesh.N, source);
  }

  if (!mesh.groups.empty()) {
    // kept_before[s]: kept input triangles before input triangle s (rows keep input order).
    std::vector<int> kept_before(static_cast<Index>(mesh.F.rows()) + 1, 0);
    int fills = 0;
    for (int s : w.face_source) {
      if (s < 0) {
        ++fills;
      } else {
        ++kept_before[static_cast<Index>(s) + 1];
      }
    }
    std::partial_sum(kept_before.begin(), kept_before.end(), kept_before.begin());
    for (FaceGroup& g : mesh.groups) {
      const int first = kept_before[g.first_face];
      g.face_count = kept_before[g.first_face + g.face_count] - first;
      g.first_face = first;
    }
    if (fills > 0) mesh.groups.push_back({"filled_holes", kept_before.back(), fills});
  }
  mesh.V = V;
  mesh.F = to_matrix(F);
}

std::string count_phrase(int n, const char* one, const char* many) {
  return fmt::format("{} {}", n, n == 1 ? one : many);
}

}  // namespace

void MeshRepairOptions::validate() const {
  SCULPTOR_CHECK(std::isfinite(merge_tolerance) && merge_tolerance >= 0 && merge_tolerance < 1,
                 InvalidArgument,
                 "MeshRepairOptions: merge_tolerance is {}, expected 0 <= value < 1 (a share "
                 "of the bounding-box diagonal)",
                 merge_tolerance);
  SCULPTOR_CHECK(
      std::isfinite(debris_area_fraction) && debris_area_fraction >= 0 && debris_area_fraction < 1,
      InvalidArgument, "MeshRepairOptions: debris_area_fraction is {}, expected 0 <= value < 1",
      debris_area_fraction);
  SCULPTOR_CHECK(std::isfinite(max_hole_diameter_mm) && max_hole_diameter_mm >= 0, InvalidArgument,
                 "MeshRepairOptions: max_hole_diameter_mm is {}, expected a finite value >= 0",
                 max_hole_diameter_mm);
}

bool MeshRepairReport::changed() const {
  return vertices_merged > 0 || degenerate_removed > 0 || duplicate_faces_removed > 0 ||
         nonmanifold_fixed > 0 || nonmanifold_faces_dropped > 0 || pieces_removed > 0 ||
         holes_filled > 0 || faces_reoriented > 0;
}

std::string MeshRepairReport::summary() const {
  std::vector<std::string> done;
  if (vertices_merged)
    done.push_back("welded " + count_phrase(vertices_merged, "vertex", "vertices"));
  if (degenerate_removed)
    done.push_back("removed " +
                   count_phrase(degenerate_removed, "degenerate triangle", "degenerate triangles"));
  if (duplicate_faces_removed)
    done.push_back("removed " + count_phrase(duplicate_faces_removed, "duplicate triangle",
                                             "duplicate triangles"));
  if (nonmanifold_fixed)
    done.push_back("fixed " +
                   count_phrase(nonmanifold_fixed, "non-manifold edge", "non-manifold edges"));
  if (nonmanifold_faces_dropped)
    done.push_back("dropped " + count_phrase(nonmanifold_faces_dropped, "triangle", "triangles") +
                   " on non-manifold edges");
  if (pieces_removed)
    done.push_back("removed " + count_phrase(pieces_removed, "debris piece", "debris pieces") +
                   " (" + count_phrase(faces_removed_as_debris, "triangle", "triangles") + ")");
  if (holes_filled) done.push_back("filled " + count_phrase(holes_filled, "hole", "holes"));
  if (faces_reoriented)
    done.push_back("reoriented " + count_phrase(faces_reoriented, "triangle", "triangles"));
  std::string line = done.empty() ? "nothing to repair" : fmt::format("{}", fmt::join(done, ", "));
  if (nonmanifold_edges > nonmanifold_fixed)
    line += "; " +
            count_phrase(nonmanifold_edges - nonmanifold_fixed, "non-manifold edge",
                         "non-manifold edges") +
            " left";
  if (boundary_loops_left)
    line +=
        "; " + count_phrase(boundary_loops_left, "boundary loop", "boundary loops") + " left open";
  return line;
}

MeshRepairReport repair_mesh(TriMesh& mesh, const MeshRepairOptions& o) {
  o.validate();
  check_input(mesh);
  MeshRepairReport r;
  const Index n_in = static_cast<Index>(mesh.V.rows());
  double diagonal = 0;
  if (n_in > 0) diagonal = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).norm();
  const double tol = o.merge_tolerance * diagonal;
  const double min_area = tol * tol;

  Work w;
  w.V = mesh.V;
  w.vertex_source.resize(n_in);
  std::iota(w.vertex_source.begin(), w.vertex_source.end(), 0);
  w.F = to_rows(mesh.F);
  if (mesh.F_uv.rows() > 0) w.F_uv = to_rows(mesh.F_uv);
  if (mesh.F_n.rows() > 0) w.F_n = to_rows(mesh.F_n);
  w.face_source.resize(w.F.size());
  std::iota(w.face_source.begin(), w.face_source.end(), 0);
  w.flipped.assign(w.F.size(), false);

  const std::vector<int> rep = weld_vertices(mesh.V, tol);
  for (Index v = 0; v < n_in; ++v) r.vertices_merged += rep[v] != static_cast<int>(v) ? 1 : 0;
  for (Tri& t : w.F)
    for (int& v : t) v = rep[v];
  if (o.remove_degenerate) remove_degenerate_faces(w, min_area, r);
  r.nonmanifold_edges = count_nonmanifold_edges(to_matrix(w.F));
  if (o.fix_nonmanifold) {
    drop_dangling_faces(w, r);
    split_nonmanifold(w, r);
    r.nonmanifold_fixed = r.nonmanifold_edges - count_nonmanifold_edges(to_matrix(w.F));
  }
  if (o.debris_area_fraction > 0) remove_debris(w, o.debris_area_fraction, r);
  if (o.max_hole_diameter_mm > 0) fill_holes(w, o.max_hole_diameter_mm, min_area, r);
  if (o.orient) orient_pieces(w);
  for (Index f = 0; f < w.F.size(); ++f)
    r.faces_reoriented += w.flipped[f] && w.face_source[f] >= 0 ? 1 : 0;
  r.boundary_loops_left = static_cast<int>(boundary_loops(w.F).size());
  if (r.changed()) write_back(w, rep, mesh);
  return r;
}

MeshRepairReport inspect_mesh(const TriMesh& mesh, const MeshRepairOptions& o) {
  TriMesh copy = mesh;
  return repair_mesh(copy, o);
}

double guess_unit_scale(const TriMesh& mesh, double expected_size_mm) {
  SCULPTOR_CHECK(std::isfinite(expected_size_mm) && expected_size_mm > 0, InvalidArgument,
                 "guess_unit_scale: expected_size_mm is {}, expected a finite value > 0",
                 expected_size_mm);
  SCULPTOR_CHECK(mesh.V.rows() > 0 && mesh.V.allFinite(), InvalidArgument,
                 "guess_unit_scale: the mesh has {} vertices{}, expected a non-empty mesh with "
                 "finite positions",
                 mesh.V.rows(), mesh.V.allFinite() ? "" : " (some not finite)");
  const double diagonal = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).norm();
  SCULPTOR_CHECK(diagonal > 0, InvalidArgument,
                 "guess_unit_scale: the mesh's bounding-box diagonal is 0, expected a size");
  constexpr double kFitsWithin = 3.0;  // a skull is 1/3 .. 3 times the expected size
  if (diagonal * kFitsWithin >= expected_size_mm && diagonal <= kFitsWithin * expected_size_mm)
    return 1.0;
  double best = 1.0;
  for (double scale : {10.0, 25.4, 1000.0})  // cm, inch, m
    if (std::abs(std::log(diagonal * scale / expected_size_mm)) <
        std::abs(std::log(diagonal * best / expected_size_mm)))
      best = scale;
  return best;
}

}  // namespace sculptor
