#pragma once
// Neutralisation of an expression scan (paper eq. E_L, "per-subject neutralisation"): the scan's
// face x is explained as a personal template plus an expression, x ~ T_p + E phi, with T_p kept
// near an identity space (E_sreg) -- here the PCA of neutral faces, T_p ~ mu + B beta. On
// registered scans (fixed topology) E_vert is linear, so the alternation of the paper reduces
// to one regularised least-squares problem in (beta, phi) with phi in [0, 1] (ICT weights),
// solved by a few projected active-set steps; the neutral face is then x - E phi (the scan's own
// detail is kept; only the expression is taken out). E_edge and E_lap act on meshes that are
// not yet registered and have nothing to do here.
#include <Eigen/Core>

#include "sculptor/core/pca.hpp"

namespace sculptor::learning {

struct NeutraliseOptions {
  double lambda_identity = 0.08;    // on beta / sqrt(variance) (paper: lambda_b)
  double lambda_expression = 0.3;  // on phi (0.01-3 tried on the virtual LUCY: 0.3 best)
  int active_set_steps = 5;
  void validate() const;
};

struct Neutralised {
  Eigen::VectorXd neutral;  // 3 V_face: the scan without its expression
  Eigen::VectorXd phi;      // expression weights, 0..1
  Eigen::VectorXd beta;     // identity coefficients (whitened: beta_k / sqrt(variance_k))
  double residual_rms_mm = 0.0;  // |mu + B beta + E phi - x| per vertex
};

// scan_face, identity.mean: 3 V_face; identity.components: 3 V_face x k; E: 3 V_face x n.
Neutralised neutralise_face(const Eigen::VectorXd& scan_face, const Pca& identity, const Eigen::MatrixXd& E,
                            const NeutraliseOptions& options = {});

}  // namespace sculptor::learning
