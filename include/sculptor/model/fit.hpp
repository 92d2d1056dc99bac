#pragma once
// Fitting the model's identity (shape beta, trait gamma) to a scan in the model's topology
// (paper, "Model Evaluation": E_face + lambda_b E_beta + lambda_g E_gamma, lambda = 0.08):
//   min_c  1/n sum_{v in parts} |T_v + S_v beta + D_v gamma - y_v|^2 + lambda_b |beta|^2 + lambda_g |gamma|^2
// over the vertices of the chosen parts only (the others are predicted: skull completion).
// Linear least squares, solved exactly; the pose stays zero because registered scans are in
// the model frame (registration has removed the rigid motion).
#include <Eigen/Core>
#include <Eigen/Cholesky>
#include <string>
#include <vector>

#include "sculptor/model/model.hpp"

namespace sculptor {

struct FitOptions {
  std::vector<std::string> parts;  // parts in the data term; empty = every part
  int num_shape = -1;              // leading components used; -1 = all the model has
  int num_trait = -1;
  double lambda_shape = 0.08;  // lambda_b (paper)
  double lambda_trait = 0.08;  // lambda_g (paper)
  void validate(const SculptorModel& model) const;
};

struct FitResult {
  Eigen::VectorXd shape, trait;  // beta, gamma
  Eigen::VectorXd vertices;      // 3V: the whole fitted head, observed and predicted parts
};

// Caches the normal equations of one (model, options) pair: each fit is then one solve.
class LinearFitter {
 public:
  LinearFitter(const SculptorModel& model, const FitOptions& options = {});
  FitResult fit(const Eigen::VectorXd& target) const;  // 3V, only the fitted parts are read
  int num_shape() const { return ks_; }
  int num_trait() const { return kt_; }

 private:
  Eigen::VectorXd mean_;     // 3V
  Eigen::MatrixXd basis_;    // 3V x (ks + kt)
  std::vector<Eigen::Index> rows_;  // coordinate rows in the data term
  Eigen::LDLT<Eigen::MatrixXd> normal_;
  int ks_ = 0, kt_ = 0;
};

// Vertex coordinate rows (3v + xyz) of the named parts.
std::vector<Eigen::Index> part_rows(const SculptorModel& model, const std::vector<std::string>& parts);

}  // namespace sculptor
