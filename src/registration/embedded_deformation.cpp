#include "sculptor/registration/embedded_deformation.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include "block_system.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"
#include "setup.hpp"

namespace sculptor::registration {

EmbeddedDeformationOptions EmbeddedDeformationOptions::mandible() { return {}; }

EmbeddedDeformationOptions EmbeddedDeformationOptions::maxilla() {
  EmbeddedDeformationOptions o;
  o.lambda_d = 0.5;  // "small holes and fragments exist in the raw maxilla mesh"
  o.lambda_l = 0.005;
  o.lambda_r = 0.0005;
  return o;
}

std::vector<double> EmbeddedDeformationOptions::refined_schedule() {
  return {50.0, 30.0, 20.0, 12.0, 8.0, 5.0, 3.0, 2.0};
}

void EmbeddedDeformationOptions::validate() const {
  SCULPTOR_CHECK(!node_spacing_mm.empty(), InvalidArgument,
                 "embedded deformation: node_spacing_mm is empty (need at least one stage)");
  for (double s : node_spacing_mm)
    SCULPTOR_CHECK(s > 0 && std::isfinite(s), InvalidArgument,
                   "embedded deformation: node spacing {} mm must be positive", s);
  SCULPTOR_CHECK(lambda_d >= 0 && lambda_d <= 1, InvalidArgument,
                 "embedded deformation: lambda_d {} outside [0, 1]", lambda_d);
  SCULPTOR_CHECK(lambda_l >= 0 && std::isfinite(lambda_l), InvalidArgument,
                 "embedded deformation: lambda_l must be >= 0, got {}", lambda_l);
  SCULPTOR_CHECK(lambda_r > 0 && std::isfinite(lambda_r), InvalidArgument,
                 "embedded deformation: lambda_r must be > 0, got {}", lambda_r);
  SCULPTOR_CHECK(rotation_weight >= 0, InvalidArgument,
                 "embedded deformation: rotation_weight must be >= 0");
  SCULPTOR_CHECK(nodes_per_vertex >= 1 && nodes_per_vertex <= 8, InvalidArgument,
                 "embedded deformation: nodes_per_vertex {} outside 1..8", nodes_per_vertex);
  SCULPTOR_CHECK(graph_neighbours >= 1, InvalidArgument,
                 "embedded deformation: graph_neighbours must be >= 1");
  SCULPTOR_CHECK(iterations_per_stage >= 1, InvalidArgument,
                 "embedded deformation: iterations_per_stage must be >= 1");
  SCULPTOR_CHECK(convergence_mm >= 0, InvalidArgument,
                 "embedded deformation: convergence_mm must be >= 0");
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "embedded deformation: threads must be >= 0");
  correspondences.validate();
}

namespace {

constexpr int kB = 12;  // per node: rows of A (3 x 3) interleaved with t: index 4 d + m
constexpr int kMaxK = 8;
using Block = Eigen::Matrix<double, kB, kB>;
using Phi = Eigen::Vector4d;

struct Graph {
  Eigen::MatrixX3d g;                        // node positions
  std::vector<double> node_weight;           // regularisation factor per node
  std::vector<std::array<int, kMaxK>> vnode; // per vertex: its nodes
  std::vector<std::array<double, kMaxK>> vw; // and their normalised weights
  std::vector<std::pair<int, int>> edges;    // j < k
  int k = 4;
};

// Greedy Poisson-disk sampling of the vertices with radius r (hash grid of cell r).
std::vector<int> sample_nodes(const Eigen::MatrixX3d& V, double r) {
  std::unordered_map<std::uint64_t, std::vector<int>> grid;
  auto cell = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3i((p / r).array().floor().cast<int>());
  };
  auto hash = [](int x, int y, int z) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(x) & 0x1FFFFF) << 42) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(y) & 0x1FFFFF) << 21) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(z) & 0x1FFFFF));
  };
  std::vector<int> nodes;
  const double r2 = r * r;
  for (int i = 0; i < V.rows(); ++i) {
    const Eigen::Vector3d p = V.row(i).transpose();
    const Eigen::Vector3i c = cell(p);
    bool free = true;
    for (int dx = -1; dx <= 1 && free; ++dx)
      for (int dy = -1; dy <= 1 && free; ++dy)
        for (int dz = -1; dz <= 1 && free; ++dz) {
          const auto it = grid.find(hash(c.x() + dx, c.y() + dy, c.z() + dz));
          if (it == grid.end()) continue;
          for (int n : it->second)
            if ((V.row(n).transpose() - p).squaredNorm() < r2) {
              free = false;
              break;
            }
        }
    if (free) {
      nodes.push_back(i);
      grid[hash(c.x(), c.y(), c.z())].push_back(i);
    }
  }
  return nodes;
}

Graph build_graph(const Eigen::MatrixX3d& V, double sigma, int k, int graph_neighbours,
                  const Eigen::VectorXd& reg_weights, int threads) {
  Graph G;
  const std::vector<int> nodes = sample_nodes(V, sigma);
  const int nn = static_cast<int>(nodes.size());
  G.g.resize(nn, 3);
  G.node_weight.resize(static_cast<size_t>(nn));
  for (int j = 0; j < nn; ++j) {
    G.g.row(j) = V.row(nodes[static_cast<size_t>(j)]);
    G.node_weight[static_cast<size_t>(j)] =
        reg_weights.size() ? reg_weights(nodes[static_cast<size_t>(j)]) : 1.0;
  }
  G.k = std::min(k, nn);
  const PointIndex index(G.g);
  const int n = static_cast<int>(V.rows());
  G.vnode.resize(static_cast<size_t>(n));
  G.vw.resize(static_cast<size_t>(n));
  const double inv2s2 = 1.0 / (2.0 * sigma * sigma);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int i = 0; i < n; ++i) {
    std::vector<int> idx;
    std::vector<double> d2;
    index.knn(V.row(i).transpose(), G.k, idx, d2);
    auto& vn = G.vnode[static_cast<size_t>(i)];
    auto& vw = G.vw[static_cast<size_t>(i)];
    vn.fill(-1);
    vw.fill(0.0);
    // Relative to the nearest node so that a vertex far from every node keeps finite weights.
    double sum = 0;
    for (int a = 0; a < G.k; ++a) {
      vn[static_cast<size_t>(a)] = idx[static_cast<size_t>(a)];
      vw[static_cast<size_t>(a)] = std::exp(-(d2[static_cast<size_t>(a)] - d2[0]) * inv2s2);
      sum += vw[static_cast<size_t>(a)];
    }
    for (int a = 0; a < G.k; ++a) vw[static_cast<size_t>(a)] /= sum;
  }
  std::vector<std::pair<int, int>> edges;
  for (int j = 0; j < nn; ++j) {
    std::vector<int> idx;
    std::vector<double> d2;
    index.knn(G.g.row(j).transpose(), graph_neighbours + 1, idx, d2);
    for (int o : idx)
      if (o != j) edges.emplace_back(std::min(j, o), std::max(j, o));
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  G.edges = std::move(edges);
  return G;
}

// A residual r = sum_a (I3 kron phi_a^T) p_a + const over a few nodes.
struct Term {
  std::array<int, 3 * kMaxK> node{};
  std::array<Phi, 3 * kMaxK> phi{};
  int size = 0;
  void add(int j, const Phi& f) {
    for (int a = 0; a < size; ++a)
      if (node[static_cast<size_t>(a)] == j) {
        phi[static_cast<size_t>(a)] += f;
        return;
      }
    node[static_cast<size_t>(size)] = j;
    phi[static_cast<size_t>(size)] = f;
    ++size;
  }
};

class Problem {
 public:
  Problem(const Eigen::MatrixX3d& V0, const Eigen::MatrixX3i& F, const Graph& G,
          const LandmarkPairs& lm, const EmbeddedDeformationOptions& o, double sigma)
      : V0_(V0), F_(F), G_(G), lm_(lm), o_(o), sigma_(sigma) {
    const int nn = static_cast<int>(G.g.rows());
    p_ = Eigen::VectorXd::Zero(nn * kB);
    for (int j = 0; j < nn; ++j)
      for (int d = 0; d < 3; ++d) p_(j * kB + 4 * d + d) = 1.0;
    std::vector<std::pair<int, int>> pairs;
    for (size_t i = 0; i < G.vnode.size(); ++i)
      for (int a = 0; a < G.k; ++a)
        for (int b = a + 1; b < G.k; ++b)
          pairs.emplace_back(G.vnode[i][static_cast<size_t>(a)], G.vnode[i][static_cast<size_t>(b)]);
    for (const auto& e : G.edges) pairs.push_back(e);
    for (int l = 0; l < lm.size(); ++l) {
      const Term t = landmark_term(l);
      for (int a = 0; a < t.size; ++a)
        for (int b = a + 1; b < t.size; ++b) pairs.emplace_back(t.node[static_cast<size_t>(a)], t.node[static_cast<size_t>(b)]);
    }
    sys_ = std::make_unique<detail::BlockSystem<kB>>(nn, pairs, o.separable_preconditioner);
  }

  int unknowns() const { return static_cast<int>(p_.size()); }
  double solve_seconds() const { return sys_->solve_seconds(); }

  Eigen::Vector3d deform_vertex(const Eigen::VectorXd& p, int i) const {
    Eigen::Vector3d out = Eigen::Vector3d::Zero();
    const Eigen::Vector3d v = V0_.row(i).transpose();
    for (int a = 0; a < G_.k; ++a) {
      const int j = G_.vnode[static_cast<size_t>(i)][static_cast<size_t>(a)];
      const double w = G_.vw[static_cast<size_t>(i)][static_cast<size_t>(a)];
      out += w * (node_map(p, j, v));
    }
    return out;
  }
  Eigen::MatrixX3d deform(const Eigen::VectorXd& p, int threads) const {
    Eigen::MatrixX3d V(V0_.rows(), 3);
    const int n = static_cast<int>(V0_.rows());
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int i = 0; i < n; ++i) V.row(i) = deform_vertex(p, i).transpose();
    return V;
  }
  const Eigen::VectorXd& params() const { return p_; }

  struct Energy {
    double data = 0, landmark = 0, reg = 0;
    double total() const { return data + landmark + reg; }
  };

  // E at p for fixed correspondences; with build, also the Gauss-Newton system at p.
  Energy evaluate(const Eigen::VectorXd& p, const Correspondences& c, bool build) {
    Energy E;
    if (build) sys_->clear();
    const double nf = std::max<size_t>(1, c.vertex.size());
    const double nb = std::max<size_t>(1, c.back_face.size());
    const double ld = o_.lambda_d;
    // E_d: template -> scan.
    for (size_t m = 0; m < c.vertex.size(); ++m)
      E.data += data_term(p, c.vertex[m], c.target_point[m], c.target_normal[m], ld / nf,
                          (1 - ld) / nf, build);
    // E_d: scan -> template.
    for (size_t m = 0; m < c.back_face.size(); ++m)
      E.data += surface_term(p, c.back_face[m], c.back_bary[m], c.back_point[m], c.back_normal[m],
                             ld / nb, (1 - ld) / nb, build);
    // E_lmk.
    for (int l = 0; l < lm_.size(); ++l) {
      const Term t = landmark_term(l);
      Eigen::Vector3d r = -lm_.on_target.row(l).transpose();
      for (int k = 0; k < 3; ++k) {
        const SurfaceLocation& loc = lm_.on_template[static_cast<size_t>(l)];
        r += loc.bary(k) * deform_vertex(p, F_(loc.face, k));
      }
      E.landmark += o_.lambda_l * r.squaredNorm();
      if (build) accumulate(t, r, o_.lambda_l * Eigen::Matrix3d::Identity());
    }
    // E_reg: graph edges, both directions.
    for (const auto& [j, k] : G_.edges) {
      const double w = o_.lambda_r * std::max(G_.node_weight[static_cast<size_t>(j)],
                                               G_.node_weight[static_cast<size_t>(k)]);
      for (int dir = 0; dir < 2; ++dir) {
        const int a = dir == 0 ? j : k, b = dir == 0 ? k : j;
        const Eigen::Vector3d ga = G_.g.row(a).transpose(), gb = G_.g.row(b).transpose();
        const Eigen::Vector3d r = node_map(p, a, gb) - (gb + translation(p, b));
        E.reg += w * r.squaredNorm();
        if (build) {
          Term t;
          Phi fa;
          fa << gb - ga, 1.0;
          t.add(a, fa);
          t.add(b, Phi(0, 0, 0, -1));
          accumulate(t, r, w * Eigen::Matrix3d::Identity());
        }
      }
    }
    // E_rot: columns of A_j orthonormal.
    const int nn = static_cast<int>(G_.g.rows());
    for (int j = 0; j < nn; ++j) {
      const double w = o_.lambda_r * o_.rotation_weight * sigma_ * sigma_ *
                       G_.node_weight[static_cast<size_t>(j)];
      if (w == 0) continue;
      Eigen::Matrix3d A;
      for (int d = 0; d < 3; ++d)
        for (int m = 0; m < 3; ++m) A(d, m) = p(j * kB + 4 * d + m);
      Eigen::Matrix<double, 6, 1> r;
      Eigen::Matrix<double, 6, kB> J = Eigen::Matrix<double, 6, kB>::Zero();
      const int pairs[6][2] = {{0, 1}, {0, 2}, {1, 2}, {0, 0}, {1, 1}, {2, 2}};
      for (int q = 0; q < 6; ++q) {
        const int a = pairs[q][0], b = pairs[q][1];
        r(q) = A.col(a).dot(A.col(b)) - (a == b ? 1.0 : 0.0);
        for (int d = 0; d < 3; ++d) {
          J(q, 4 * d + a) += A(d, b);
          J(q, 4 * d + b) += A(d, a);
        }
      }
      E.reg += w * r.squaredNorm();
      if (build) {
        sys_->block(j, j) += w * J.transpose() * J;
        sys_->rhs().segment<kB>(j * kB) -= w * J.transpose() * r;
      }
    }
    return E;
  }

  // One Levenberg-Marquardt step; returns the energy before and after.
  std::pair<Energy, Energy> step(const Correspondences& c) {
    const Energy e0 = evaluate(p_, c, true);
    Eigen::VectorXd delta;
    for (int attempt = 0; attempt < 8; ++attempt) {
      SCULPTOR_CHECK(sys_->solve(mu_, 1e-9, delta, true, o_.pcg_iterations, o_.pcg_tolerance), NumericalError,
                     "embedded deformation: the sparse solve failed (sigma {} mm, {} unknowns)",
                     sigma_, p_.size());
      const Eigen::VectorXd trial = p_ + delta;
      const Energy e1 = evaluate(trial, c, false);
      if (e1.total() <= e0.total()) {
        p_ = trial;
        mu_ = std::max(1e-8, mu_ / 3.0);
        return {e0, e1};
      }
      mu_ *= 8.0;
    }
    return {e0, e0};
  }

 private:
  static Eigen::Vector3d translation(const Eigen::VectorXd& p, int j) {
    return {p(j * kB + 3), p(j * kB + 7), p(j * kB + 11)};
  }
  // A_j (x - g_j) + g_j + t_j.
  Eigen::Vector3d node_map(const Eigen::VectorXd& p, int j, const Eigen::Vector3d& x) const {
    const Eigen::Vector3d gj = G_.g.row(j).transpose();
    const Eigen::Vector3d dx = x - gj;
    Eigen::Vector3d out;
    for (int d = 0; d < 3; ++d)
      out(d) = p(j * kB + 4 * d) * dx(0) + p(j * kB + 4 * d + 1) * dx(1) +
               p(j * kB + 4 * d + 2) * dx(2) + p(j * kB + 4 * d + 3) + gj(d);
    return out;
  }
  void vertex_term(int i, double scale, Term& t) const {
    const Eigen::Vector3d v = V0_.row(i).transpose();
    for (int a = 0; a < G_.k; ++a) {
      const int j = G_.vnode[static_cast<size_t>(i)][static_cast<size_t>(a)];
      Phi f;
      f << v - G_.g.row(j).transpose(), 1.0;
      t.add(j, scale * G_.vw[static_cast<size_t>(i)][static_cast<size_t>(a)] * f);
    }
  }
  Term landmark_term(int l) const {
    Term t;
    const SurfaceLocation& loc = lm_.on_template[static_cast<size_t>(l)];
    for (int k = 0; k < 3; ++k)
      if (loc.bary(k) != 0) vertex_term(F_(loc.face, k), loc.bary(k), t);
    return t;
  }
  double surface_term(const Eigen::VectorXd& p, int f, const Eigen::Vector3d& bary,
                      const Eigen::Vector3d& q, const Eigen::Vector3d& n, double a, double b,
                      bool build) {
    Eigen::Vector3d r = -q;
    int main_corner = 0;
    for (int k = 0; k < 3; ++k) {
      if (bary(k) == 0) continue;
      r += bary(k) * deform_vertex(p, F_(f, k));
      if (bary(k) > bary(main_corner)) main_corner = k;
    }
    const double nr = n.dot(r);
    // The residual is exact; its Jacobian is that of the triangle's main corner (the offset
    // from that corner to the closest point moves with it). This keeps the sparsity of the
    // vertex terms, a third of the nonzeros of the exact triangle coupling; the
    // Levenberg-Marquardt acceptance test uses the exact energy.
    if (build) {
      Term t;
      vertex_term(F_(f, main_corner), 1.0, t);
      accumulate(t, r, a * Eigen::Matrix3d::Identity() + b * n * n.transpose());
    }
    return a * r.squaredNorm() + b * nr * nr;
  }
  double data_term(const Eigen::VectorXd& p, int i, const Eigen::Vector3d& q,
                   const Eigen::Vector3d& n, double a, double b, bool build) {
    const Eigen::Vector3d r = deform_vertex(p, i) - q;
    const double nr = n.dot(r);
    if (build) {
      Term t;
      vertex_term(i, 1.0, t);
      accumulate(t, r, a * Eigen::Matrix3d::Identity() + b * n * n.transpose());
    }
    return a * r.squaredNorm() + b * nr * nr;
  }
  // H += J^T M J and rhs -= J^T M r for the term's residual r.
  void accumulate(const Term& t, const Eigen::Vector3d& r, const Eigen::Matrix3d& M) {
    const Eigen::Vector3d Mr = M * r;
    for (int a = 0; a < t.size; ++a) {
      const int ja = t.node[static_cast<size_t>(a)];
      const Phi& fa = t.phi[static_cast<size_t>(a)];
      for (int d = 0; d < 3; ++d) sys_->rhs().segment<4>(ja * kB + 4 * d) -= Mr(d) * fa;
      for (int b = 0; b < t.size; ++b) {
        const int jb = t.node[static_cast<size_t>(b)];
        if (ja > jb) continue;
        const Eigen::Matrix4d ff = fa * t.phi[static_cast<size_t>(b)].transpose();
        Block& blk = sys_->block(ja, jb);
        for (int d = 0; d < 3; ++d)
          for (int e = 0; e < 3; ++e) blk.block<4, 4>(4 * d, 4 * e) += M(d, e) * ff;
      }
    }
  }

  const Eigen::MatrixX3d& V0_;
  const Eigen::MatrixX3i& F_;
  const Graph& G_;
  const LandmarkPairs& lm_;
  const EmbeddedDeformationOptions& o_;
  double sigma_;
  Eigen::VectorXd p_;
  double mu_ = 1e-4;
  std::unique_ptr<detail::BlockSystem<kB>> sys_;
};

}  // namespace

Eigen::VectorXd region_weights(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& centres,
                               double radius_mm, double factor) {
  SCULPTOR_CHECK(radius_mm > 0 && factor > 0 && std::isfinite(factor), InvalidArgument,
                 "region_weights: radius {} mm and factor {} must be positive", radius_mm, factor);
  SCULPTOR_CHECK(centres.allFinite(), InvalidArgument, "region_weights: non-finite centre");
  Eigen::VectorXd w = Eigen::VectorXd::Ones(V.rows());
  const double r2 = radius_mm * radius_mm;
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (Eigen::Index c = 0; c < centres.rows(); ++c)
      if ((V.row(i) - centres.row(c)).squaredNorm() <= r2) {
        w(i) = factor;
        break;
      }
  return w;
}

RegistrationResult register_embedded_deformation(const TriMesh& template_mesh,
                                                 const TriMesh& target,
                                                 const LandmarkPairs& landmarks,
                                                 const EmbeddedDeformationOptions& options,
                                                 const Eigen::VectorXd& regularisation_weights) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  options.validate();
  check_registration_mesh(template_mesh, "template");
  check_registration_mesh(target, "target", options.correspondences.allow_nonmanifold_target);
  landmarks.validate(template_mesh);
  SCULPTOR_CHECK(regularisation_weights.size() == 0 ||
                     regularisation_weights.size() == template_mesh.V.rows(),
                 InvalidArgument,
                 "embedded deformation: {} regularisation weights for {} template vertices",
                 regularisation_weights.size(), template_mesh.V.rows());
  SCULPTOR_CHECK(regularisation_weights.size() == 0 ||
                     (regularisation_weights.array().isFinite().all() &&
                      (regularisation_weights.array() > 0).all()),
                 InvalidArgument, "embedded deformation: regularisation weights must be > 0");
  const int threads = thread_count(options.threads);

  RegistrationResult result;
  result.mesh = template_mesh;
  result.initial_alignment = detail::landmark_alignment(template_mesh, landmarks, options.align_landmarks);
  Eigen::MatrixX3d V = result.initial_alignment.apply(template_mesh.V);
  SCULPTOR_CHECK(options.fold_reference.size() == 0 || options.fold_reference.rows() == template_mesh.V.rows(),
                 InvalidArgument, "embedded deformation: fold_reference has {} rows, the template {} vertices",
                 options.fold_reference.rows(), template_mesh.V.rows());
  // the fold guard's reference
  const Eigen::MatrixX3d V_aligned =
      options.fold_reference.size() == 0 ? V : result.initial_alignment.apply(options.fold_reference);

  const SurfaceIndex target_index(target);
  const std::vector<int> samples = sample_target_vertices(
      static_cast<int>(target.V.rows()), options.correspondences.max_target_samples);
  CorrespondenceOptions copts = options.correspondences;
  copts.threads = threads;

  for (double sigma : options.node_spacing_mm) {
    const auto t_stage = Clock::now();
    StageReport report;
    report.name = fmt::format("sigma {:g} mm", sigma);
    const Graph G = build_graph(V, sigma, options.nodes_per_vertex, options.graph_neighbours,
                                regularisation_weights, threads);
    Problem problem(V, template_mesh.F, G, landmarks, options, sigma);
    report.unknowns = problem.unknowns();
    Eigen::MatrixX3d current = V;
    for (int it = 0; it < options.iterations_per_stage; ++it) {
      const auto t_corr = Clock::now();
      const Correspondences c = find_correspondences(current, template_mesh.F, target_index, samples, copts);
      report.correspondence_seconds += std::chrono::duration<double>(Clock::now() - t_corr).count();
      SCULPTOR_CHECK(c.vertex.size() >= 3, NumericalError,
                     "embedded deformation: only {} template vertices found a scan point within "
                     "{} mm (sigma {} mm); are the meshes aligned and in the same units?",
                     c.vertex.size(), copts.max_distance_mm, sigma);
      const auto [e0, e1] = problem.step(c);
      if (it == 0) report.energy_start = e0.total();
      report.energy_end = e1.total();
      report.data_energy = e1.data;
      report.landmark_energy = e1.landmark;
      report.regularisation_energy = e1.reg;
      report.template_matches = static_cast<int>(c.vertex.size());
      report.scan_matches = static_cast<int>(c.back_face.size());
      report.mean_distance_mm = mean_match_distance(current, c);
      report.iterations = it + 1;
      const Eigen::MatrixX3d next = problem.deform(problem.params(), threads);
      const double moved = std::sqrt((next - current).rowwise().squaredNorm().maxCoeff());
      current = next;
      if (moved <= options.convergence_mm) break;
    }
    SCULPTOR_CHECK(current.allFinite(), NumericalError,
                   "embedded deformation: non-finite vertices after the sigma {} mm stage", sigma);
    if (options.repair_folds) {
      const FlipRepairReport fr = repair_flips(current, V_aligned, template_mesh.F, options.fold_repair);
      report.folds_repaired = fr.bad_before;
      report.folds_left = fr.bad_after;
    }
    V = current;
    report.seconds = std::chrono::duration<double>(Clock::now() - t_stage).count();
    report.solve_seconds = problem.solve_seconds();  // a fresh system per stage
    result.stages.push_back(report);
  }
  detail::finish_result(result, V, std::chrono::duration<double>(Clock::now() - t_start).count());
  return result;
}

}  // namespace sculptor::registration
