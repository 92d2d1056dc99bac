#include "sculptor/model/fit.hpp"

#include "sculptor/core/error.hpp"

namespace sculptor {

void FitOptions::validate(const SculptorModel& m) const {
  SCULPTOR_CHECK(lambda_shape >= 0 && lambda_trait >= 0, InvalidArgument,
                 "FitOptions: lambda_shape {} and lambda_trait {} must be >= 0", lambda_shape,
                 lambda_trait);
  SCULPTOR_CHECK(num_shape >= -1 && num_shape <= m.num_shape(), InvalidArgument,
                 "FitOptions.num_shape is {}, the model has {}", num_shape, m.num_shape());
  SCULPTOR_CHECK(num_trait >= -1 && num_trait <= m.num_trait(), InvalidArgument,
                 "FitOptions.num_trait is {}, the model has {}", num_trait, m.num_trait());
  for (const std::string& p : parts)
    SCULPTOR_CHECK(m.find_part(p) >= 0, InvalidArgument, "FitOptions.parts: the model has no part '{}'",
                   p);
}

std::vector<Eigen::Index> part_rows(const SculptorModel& m, const std::vector<std::string>& parts) {
  std::vector<Eigen::Index> rows;
  for (const ModelPart& p : m.parts) {
    if (!parts.empty() && std::find(parts.begin(), parts.end(), p.name) == parts.end()) continue;
    for (Eigen::Index r = 3 * p.first_vertex; r < 3 * (p.first_vertex + p.num_vertices); ++r)
      rows.push_back(r);
  }
  return rows;
}

LinearFitter::LinearFitter(const SculptorModel& m, const FitOptions& o) {
  o.validate(m);
  ks_ = o.num_shape == -1 ? m.num_shape() : o.num_shape;
  kt_ = o.num_trait == -1 ? m.num_trait() : o.num_trait;
  SCULPTOR_CHECK(ks_ + kt_ > 0, InvalidArgument, "LinearFitter: no components to fit");
  const Eigen::Index D = 3 * static_cast<Eigen::Index>(m.num_vertices());
  mean_ = Eigen::Map<const Eigen::VectorXf>(m.v_template.data(), D).cast<double>();
  basis_.resize(D, ks_ + kt_);
  basis_.leftCols(ks_) = m.shapedirs.leftCols(ks_).cast<double>();
  basis_.rightCols(kt_) = m.traitdirs.leftCols(kt_).cast<double>();
  rows_ = part_rows(m, o.parts);
  Eigen::MatrixXd B(static_cast<Eigen::Index>(rows_.size()), ks_ + kt_);
  for (std::size_t i = 0; i < rows_.size(); ++i) B.row(static_cast<Eigen::Index>(i)) = basis_.row(rows_[i]);
  const double n = static_cast<double>(rows_.size()) / 3.0;  // vertices in the data term
  Eigen::MatrixXd A = B.transpose() * B / n;
  A.diagonal().head(ks_).array() += o.lambda_shape;
  A.diagonal().tail(kt_).array() += o.lambda_trait;
  normal_.compute(A);
  SCULPTOR_CHECK(normal_.info() == Eigen::Success, NumericalError,
                 "LinearFitter: the normal equations are singular (no regularisation and too few "
                 "vertices?)");
}

FitResult LinearFitter::fit(const Eigen::VectorXd& y) const {
  SCULPTOR_CHECK(y.size() == mean_.size(), InvalidArgument,
                 "LinearFitter::fit: target has {} coordinates, the model {}", y.size(), mean_.size());
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(ks_ + kt_);
  for (Eigen::Index r : rows_) {
    SCULPTOR_CHECK(std::isfinite(y(r)), InvalidArgument,
                   "LinearFitter::fit: target coordinate {} (vertex {}) is not finite", r, r / 3);
    rhs += basis_.row(r).transpose() * (y(r) - mean_(r));
  }
  rhs /= static_cast<double>(rows_.size()) / 3.0;
  const Eigen::VectorXd c = normal_.solve(rhs);
  FitResult out;
  out.shape = c.head(ks_);
  out.trait = c.tail(kt_);
  out.vertices = mean_ + basis_ * c;
  return out;
}

}  // namespace sculptor
