#pragma once
// Private: symmetric sparse normal equations H x = b made of dense B x B blocks between
// "nodes" (deformation nodes, or vertices), with a pattern fixed at construction so that
// CHOLMOD analyses it once and refactors only the numbers each iteration.
#include <Eigen/CholmodSupport>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "sculptor/core/error.hpp"

namespace sculptor::registration::detail {

// Supernodal (BLAS-3 on dense supernodes) pays off for the 12 x 12 blocks of a deformation
// graph; the 3 x 3 blocks of a vertex Laplacian factor faster simplicially (measured:
// 0.08 s against 0.2 s for a 6.8k-unknown face system).
template <int B>
using CholmodFor = std::conditional_t<(B >= 6),
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Upper>,
    Eigen::CholmodSimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Upper>>;

template <int B>
class BlockSystem;
struct NoReducedSystem {};
// The coordinate-averaged system of a BlockSystem<B> with B = 3 m (see separable below).
template <int B>
using ReducedSystemOf = std::conditional_t<(B % 3 == 0), BlockSystem<B / 3>, NoReducedSystem>;

template <int B>
class BlockSystem {
  template <int>
  friend class BlockSystem;

 public:
  using Block = Eigen::Matrix<double, B, B>;

  // pairs: node pairs that interact (either order, repeats allowed); the diagonal is added.
  // separable (B = 3 m only; within a block the unknown m d + q belongs to coordinate d, as the
  // registrations lay them out): solve() preconditions conjugate gradients with the m x m
  // block system R whose blocks are the mean of each block's three coordinate sub-blocks
  // (d, d), factorised afresh every solve; R (x) I_3 equals H wherever the terms are isotropic
  // (point-to-point data, landmarks, Laplacian, graph regulariser) and differs only by the
  // normal term's b n n^T (and ED's rotation term), so CG converges in a few iterations while
  // R has (1/3)^2 of H's nonzeros and about (1/3)^3 of its factorisation cost. R's factor is
  // reused while CG converges quickly with it; if CG misses the tolerance with a reused factor,
  // R is refactorised and CG retried, and if it misses with a fresh one, H itself is
  // factorised (as without the option).
  BlockSystem(int num_nodes, const std::vector<std::pair<int, int>>& pairs, bool separable = false)
      : n_(num_nodes) {
    std::vector<std::vector<int>> rows_of(static_cast<size_t>(n_));  // column k -> rows j <= k
    for (int k = 0; k < n_; ++k) rows_of[static_cast<size_t>(k)].push_back(k);
    for (auto [a, b] : pairs) {
      if (a > b) std::swap(a, b);
      if (a != b) rows_of[static_cast<size_t>(b)].push_back(a);
    }
    for (auto& r : rows_of) {
      std::sort(r.begin(), r.end());
      r.erase(std::unique(r.begin(), r.end()), r.end());
    }
    // Pattern: column (k, cc) holds block rows j < k in full and the upper part of (k, k).
    const int dim = n_ * B;
    Eigen::VectorXi nnz_per_col(dim);
    for (int k = 0; k < n_; ++k) {
      const int full = static_cast<int>(rows_of[static_cast<size_t>(k)].size()) - 1;
      for (int cc = 0; cc < B; ++cc) nnz_per_col(k * B + cc) = full * B + cc + 1;
    }
    H_.resize(dim, dim);
    H_.reserve(nnz_per_col);
    for (int k = 0; k < n_; ++k) {
      for (int j : rows_of[static_cast<size_t>(k)]) {
        index_[key(j, k)] = static_cast<int>(blocks_.size());
        blocks_.push_back(Block::Zero());
        block_rc_.emplace_back(j, k);
      }
    }
    for (int k = 0; k < n_; ++k) {
      for (int cc = 0; cc < B; ++cc) {
        for (int j : rows_of[static_cast<size_t>(k)]) {
          const int rmax = j == k ? cc + 1 : B;
          for (int rr = 0; rr < rmax; ++rr) H_.insert(j * B + rr, k * B + cc) = 0.0;
        }
      }
    }
    H_.makeCompressed();
    // Position of (row 0 of block, column cc) in the value array, per block.
    start_.resize(blocks_.size() * B);
    for (size_t id = 0; id < blocks_.size(); ++id) {
      const auto [j, k] = block_rc_[id];
      for (int cc = 0; cc < B; ++cc) {
        const int col = k * B + cc;
        const int* inner = H_.innerIndexPtr();
        int p = H_.outerIndexPtr()[col];
        while (inner[p] != j * B) ++p;
        start_[id * B + static_cast<size_t>(cc)] = p;
      }
    }
    rhs_ = Eigen::VectorXd::Zero(dim);
    if constexpr (B % 3 == 0) {
      if (separable) reduced_ = std::make_unique<BlockSystem<B / 3>>(num_nodes, pairs);
    }
  }

  int dim() const { return n_ * B; }
  int num_blocks() const { return static_cast<int>(blocks_.size()); }
  void clear() {
    for (auto& b : blocks_) b.setZero();
    rhs_.setZero();
  }
  // Block (j, k) += M; with j > k the transpose goes to (k, j). Throws for a pair not in the
  // pattern (a programming error).
  void add(int j, int k, const Block& M) {
    if (j <= k) {
      blocks_[static_cast<size_t>(id(j, k))] += M;
    } else {
      blocks_[static_cast<size_t>(id(k, j))] += M.transpose();
    }
  }
  Block& block(int j, int k) { return blocks_[static_cast<size_t>(id(j, k))]; }  // j <= k
  Eigen::VectorXd& rhs() { return rhs_; }
  double solve_seconds() const { return solve_seconds_; }  // factorisations + solves so far
  long nonzeros() const { return static_cast<long>(H_.nonZeros()); }

  // Factorises H (plus a tiny floor on the diagonal) once and solves it for every column of B.
  bool solve_columns(const Eigen::MatrixXd& rhs, Eigen::MatrixXd& X, double floor) {
    fill_values(0.0, 0.0);
    double* val = H_.valuePtr();
    for (size_t id = 0; id < blocks_.size(); ++id) {
      const auto [j, k] = block_rc_[id];
      if (j != k) continue;
      for (int cc = 0; cc < B; ++cc) val[start_[id * B + static_cast<size_t>(cc)] + cc] += floor;
    }
    if (!factor()) return false;
    X = solver_.solve(rhs);
    return solver_.info() == Eigen::Success && X.allFinite();
  }

  // Solves (H + damping * (diag(H) + floor)) x = rhs. Returns false when the factorisation
  // fails (not positive definite). With reuse_factor, the last Cholesky factor (of an earlier,
  // similar H: the same pattern with other correspondences) preconditions conjugate gradients,
  // and H is refactored only when that does not reach pcg_tolerance in pcg_iterations; the
  // registrations need only an inexact step, since every step re-finds the correspondences.
  bool solve(double damping, double floor, Eigen::VectorXd& x, bool reuse_factor = false,
             int pcg_iterations = 20, double pcg_tolerance = 1e-6) {
    fill_values(damping, floor);
    const auto t0 = std::chrono::steady_clock::now();
    if constexpr (B % 3 == 0) {
      if (reduced_) {
        const bool ok = solve_separable(damping, floor, x, std::max(pcg_iterations, kSeparableIterations), pcg_tolerance);
        solve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (ok) return true;
        factor_valid_ = false;
        ++separable_misses_;
      }
    }
    if (reuse_factor && factor_valid_ && pcg([this](const Eigen::VectorXd& r) { return Eigen::VectorXd(solver_.solve(r)); },
                                            x, pcg_iterations, pcg_tolerance)) {
      solve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return true;
    }
    if (!factor()) return false;
    const auto t1 = std::chrono::steady_clock::now();
    x = solver_.solve(rhs_);
    solve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    return solver_.info() == Eigen::Success && x.allFinite();
  }
  int factorisations() const { return factorisations_; }
  int separable_misses() const { return separable_misses_; }  // separable CG fell back to H
  long cg_iterations() const { return cg_iterations_; }

 private:
  void fill_values(double damping, double floor) {
    double* val = H_.valuePtr();
    for (size_t id = 0; id < blocks_.size(); ++id) {
      const auto [j, k] = block_rc_[id];
      const Block& M = blocks_[id];
      for (int cc = 0; cc < B; ++cc) {
        const int p = start_[id * B + static_cast<size_t>(cc)];
        const int rmax = j == k ? cc + 1 : B;
        for (int rr = 0; rr < rmax; ++rr) val[p + rr] = M(rr, cc);
        if (j == k) val[p + cc] += damping * (M(cc, cc) + floor);
      }
    }
  }
  bool factor() {
    const auto t0 = std::chrono::steady_clock::now();
    if (!analysed_) {
      solver_.analyzePattern(H_);
      analysed_ = true;
    }
    solver_.factorize(H_);
    ++factorisations_;
    solve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    factor_valid_ = solver_.info() == Eigen::Success;
    return factor_valid_;
  }
  static constexpr int kSeparableIterations = 60;
  // R's factor is kept for the next solve while CG needed fewer iterations than this (the
  // correspondences change little between steps); measured on the full-resolution face: 8 ->
  // 12 of 40 Laplacian steps factorised, 13.6 s CPU; refactoring every step 17.1 s; 15 -> 15.7 s.
  static constexpr int kSeparableRefactorIterations = 8;
  // H's values are filled: fills and factorises the coordinate-averaged system, then CG on H.
  bool solve_separable(double damping, double floor, Eigen::VectorXd& x, int iterations, double tolerance) {
    constexpr int m = B / 3;
    auto& R = *reduced_;
    auto refactor = [&]() {
      for (size_t id = 0; id < blocks_.size(); ++id) {
        const Block& M = blocks_[id];
        auto& out = R.blocks_[id];
        for (int cc = 0; cc < m; ++cc)
          for (int rr = 0; rr < m; ++rr)
            out(rr, cc) = (M(rr, cc) + M(m + rr, m + cc) + M(2 * m + rr, 2 * m + cc)) / 3.0;
      }
      R.fill_values(damping, floor);
      return R.factor();
    };
    Eigen::MatrixXd in(static_cast<Eigen::Index>(n_) * m, 3);
    auto apply = [&](const Eigen::VectorXd& r) {
      for (int j = 0; j < n_; ++j)
        for (int d = 0; d < 3; ++d)
          for (int q = 0; q < m; ++q) in(j * m + q, d) = r(j * B + m * d + q);
      const Eigen::MatrixXd out = R.solver_.solve(in);
      Eigen::VectorXd z(r.size());
      for (int j = 0; j < n_; ++j)
        for (int d = 0; d < 3; ++d)
          for (int q = 0; q < m; ++q) z(j * B + m * d + q) = out(j * m + q, d);
      return z;
    };
    bool fresh = false;
    if (!R.factor_valid_ || last_separable_iterations_ >= kSeparableRefactorIterations) {
      if (!refactor()) return false;
      fresh = true;
    }
    long before = cg_iterations_;
    bool ok = pcg(apply, x, iterations, tolerance);
    if (!ok && !fresh) {
      if (!refactor()) return false;
      before = cg_iterations_;
      ok = pcg(apply, x, iterations, tolerance);
    }
    last_separable_iterations_ = static_cast<int>(cg_iterations_ - before);
    return ok;
  }
  // Preconditioned conjugate gradients on the current H; precondition(r) ~ H^-1 r.
  template <class Precondition>
  bool pcg(Precondition&& precondition, Eigen::VectorXd& x, int iterations, double tolerance) {
    const auto A = H_.template selfadjointView<Eigen::Upper>();
    const double bnorm = rhs_.norm();
    if (!(bnorm > 0)) {
      x = Eigen::VectorXd::Zero(rhs_.size());
      return true;
    }
    x = precondition(rhs_);
    Eigen::VectorXd r = rhs_ - A * x;
    Eigen::VectorXd z = precondition(r);
    Eigen::VectorXd p = z;
    double rz = r.dot(z);
    for (int it = 0; it < iterations; ++it) {
      if (r.norm() <= tolerance * bnorm) return x.allFinite();
      ++cg_iterations_;
      const Eigen::VectorXd Ap = A * p;
      const double pAp = p.dot(Ap);
      if (!(pAp > 0)) return false;
      const double alpha = rz / pAp;
      x += alpha * p;
      r -= alpha * Ap;
      z = precondition(r);
      const double rz_next = r.dot(z);
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
    return r.norm() <= tolerance * bnorm && x.allFinite();
  }

  static std::uint64_t key(int j, int k) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(j)) << 32) |
           static_cast<std::uint32_t>(k);
  }
  int id(int j, int k) const {
    const auto it = index_.find(key(j, k));
    SCULPTOR_CHECK(it != index_.end(), Error, "block system: pair ({}, {}) not in the pattern", j, k);
    return it->second;
  }
  int n_ = 0;
  Eigen::SparseMatrix<double> H_;
  std::vector<Block, Eigen::aligned_allocator<Block>> blocks_;
  std::vector<std::pair<int, int>> block_rc_;
  std::vector<int> start_;
  std::unordered_map<std::uint64_t, int> index_;
  Eigen::VectorXd rhs_;
  CholmodFor<B> solver_;
  bool analysed_ = false;
  double solve_seconds_ = 0.0;
  bool factor_valid_ = false;
  int factorisations_ = 0;
  int separable_misses_ = 0;
  int last_separable_iterations_ = 0;
  long cg_iterations_ = 0;
  std::unique_ptr<ReducedSystemOf<B>> reduced_;
};

}  // namespace sculptor::registration::detail
