// Face: an open radial graph about a centre inside the head. The radius is the bone's radius
// (splatted, dilated) plus a soft-tissue thickness field interpolated from craniometric
// points, filled below the jaw toward the neck, smoothed, then shaped by nose, lips, closed
// eyelids and brows.
#include "anatomy/geometry.hpp"

namespace sculptor::anatomy::detail {

Vector3d face_center() { return {0, -15, -82}; }

FaceGrid face_grid(int target_vertices) {
  FaceGrid g;
  g.az_max = rad(88);
  g.el_min = rad(-72);
  g.el_max = rad(58);
  g.n_el = std::max(10, static_cast<int>(std::lround(std::sqrt(target_vertices / 1.03))));
  g.n_az = static_cast<int>(std::lround(target_vertices / static_cast<double>(g.n_el))) | 1;
  return g;
}

namespace {
Vector3d dir_of(double az, double el) {
  return {std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
}
// Distance along the unit ray o + r d to the far side of the ellipsoid (c, semi-axes s).
double ray_ellipsoid(const Vector3d& o, const Vector3d& d, const Vector3d& c, const Vector3d& s) {
  const Vector3d oo = (o - c).cwiseQuotient(s), dd = d.cwiseQuotient(s);
  const double a = dd.squaredNorm(), b = 2 * oo.dot(dd), cc = oo.squaredNorm() - 1;
  const double disc = b * b - 4 * a * cc;
  if (disc < 0) return -1;
  return (-b + std::sqrt(disc)) / (2 * a);
}
}  // namespace

TriMesh build_face(const Layout& lay, const FaceGrid& g, const TriMesh& mandible,
                   const TriMesh& maxilla, const FaceInputs& in, int threads) {
  const AnatomyParams& p = lay.p;
  const SoftTissueThickness& st = p.soft_tissue;
  const Vector3d o = face_center();
  const int na = g.n_az, ne = g.n_el, n = na * ne;
  auto az_of = [&](int i) { return -g.az_max + 2 * g.az_max * i / (na - 1.0); };
  auto el_of = [&](int j) { return g.el_min + (g.el_max - g.el_min) * j / (ne - 1.0); };
  // 1. Outermost bone radius per grid cell.
  std::vector<double> bone(static_cast<size_t>(n), -1.0);
  for (const TriMesh* m : {&mandible, &maxilla})
    for (int k = 0; k < m->num_vertices(); ++k) {
      const Vector3d q = m->V.row(k).transpose() - o;
      const double az = std::atan2(q.x(), q.z()), el = std::atan2(q.y(), std::hypot(q.x(), q.z()));
      const int i = static_cast<int>(std::lround((az + g.az_max) / (2 * g.az_max) * (na - 1)));
      const int j = static_cast<int>(std::lround((el - g.el_min) / (g.el_max - g.el_min) * (ne - 1)));
      if (i < 0 || j < 0 || i >= na || j >= ne) continue;
      bone[j * na + i] = std::max(bone[j * na + i], q.norm());
    }
  std::vector<double> dil(bone);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<double> src(dil);
    for (int j = 0; j < ne; ++j)
      for (int i = 0; i < na; ++i) {
        double m = src[j * na + i];
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int ii = i + di, jj = j + dj;
            if (ii >= 0 && jj >= 0 && ii < na && jj < ne) m = std::max(m, src[jj * na + ii]);
          }
        dil[j * na + i] = m;
      }
  }
  // 2. Thickness: Gaussian-weighted interpolation between craniometric directions.
  struct Ctl {
    Vector3d d;
    double t;
  };
  std::vector<Ctl> ctl;
  auto add = [&](const Vector3d& pt, double t) { ctl.push_back({(pt - o).normalized(), t}); };
  add(in.nasion, st.nasion);
  add(in.glabella, st.glabella);
  add(in.a_point, st.mid_philtrum);
  add(in.prosthion, st.labrale_superius);
  add(in.infradentale, st.labrale_inferius);
  add(in.b_point, st.soft_b);
  add(in.pogonion, st.pogonion);
  add(in.menton, st.menton);
  add(in.gonion_l, st.gonion);
  add(in.gonion_r, st.gonion);
  add(in.zygion_l, st.zygion);
  add(in.zygion_r, st.zygion);
  add(in.molar_l, st.buccal);
  add(in.molar_r, st.buccal);
  add({0, 65, -5}, 5.0);
  add({55, 35, -40}, 7.0);
  add({-55, 35, -40}, 7.0);
  std::vector<double> r(static_cast<size_t>(n));
  std::vector<char> known(static_cast<size_t>(n), 0);
  const Vector3d cran_c(0, 30, -75), cran_s(71, 86, 82);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int j = 0; j < ne; ++j)
    for (int i = 0; i < na; ++i) {
      const Vector3d d = dir_of(az_of(i), el_of(j));
      double ws = 1e-4, ts = 1e-4 * 8.0;
      for (const Ctl& c : ctl) {
        const double a = std::acos(std::clamp(d.dot(c.d), -1.0, 1.0));
        const double w = std::exp(-(a * a) / (0.15 * 0.15));
        ws += w;
        ts += w * c.t;
      }
      const double t = ts / ws;
      const int k = j * na + i;
      double best = -1;
      if (dil[k] > 0) best = dil[k] + t;
      const double rc = ray_ellipsoid(o, d, cran_c, cran_s);
      if (rc > 0 && (o + rc * d).y() > -25) best = std::max(best, rc + 5.0);
      if (best > 0) {
        r[k] = best;
        known[k] = 1;
      } else if (j == 0) {
        // Neck: an elliptic cylinder about the cervical spine.
        const double rn = ray_ellipsoid(Vector3d(o.x(), 0, o.z()), Vector3d(d.x(), 0, d.z()).normalized(),
                                        Vector3d(0, 0, -65), Vector3d(55, 1e9, 45));
        r[k] = std::min(rn / std::max(std::hypot(d.x(), d.z()), 0.2), 110.0 / std::abs(d.y()));
        known[k] = 1;
      }
    }
  // 3. Fill the cells without bone (below the jaw) by a membrane, then smooth everything.
  for (int k = 0; k < n; ++k)
    if (!known[k]) r[k] = 90;
  for (int it = 0; it < 300; ++it) {
    std::vector<double> src(r);
    for (int j = 0; j < ne; ++j)
      for (int i = 0; i < na; ++i) {
        const int k = j * na + i;
        if (known[k]) continue;
        double s = 0;
        int c = 0;
        if (i > 0) { s += src[k - 1]; ++c; }
        if (i + 1 < na) { s += src[k + 1]; ++c; }
        if (j > 0) { s += src[k - na]; ++c; }
        if (j + 1 < ne) { s += src[k + na]; ++c; }
        r[k] = s / c;
      }
  }
  for (int pass = 0; pass < 6; ++pass) {
    std::vector<double> src(r);
    for (int j = 0; j < ne; ++j)
      for (int i = 0; i < na; ++i) {
        double s = 0, w = 0;
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int ii = std::clamp(i + di, 0, na - 1), jj = std::clamp(j + dj, 0, ne - 1);
            const double wk = (di == 0 ? 2.0 : 1.0) * (dj == 0 ? 2.0 : 1.0);
            s += wk * src[jj * na + ii];
            w += wk;
          }
        r[j * na + i] = s / w;
      }
  }
  // 4. Features in frontal coordinates (X, Y) of the smoothed surface.
  const double y_n = in.nasion.y();
  const double y_sn = in.ans.y() - 2.0;
  const double y_prn = y_sn + 9.0;
  const double y_sto = in.upper_incisor_edge.y() + 2.0;
  const double y_eye = y_n - 10.0;
  const double np = p.nose_projection_mm;
  std::vector<Vector3d> V(static_cast<size_t>(n));
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int j = 0; j < ne; ++j)
    for (int i = 0; i < na; ++i) {
      const int k = j * na + i;
      const Vector3d d = dir_of(az_of(i), el_of(j));
      double rr = r[k];
      const Vector3d p0 = o + rr * d;
      const double X = p0.x(), Y = p0.y();
      // Closed eyelids over an eyeball recessed behind the brow.
      for (int side = -1; side <= 1; side += 2) {
        const double ex = 31.0 * side;
        const double e = std::pow((X - ex) / 17.0, 2) + std::pow((Y - y_eye) / 11.0, 2);
        const double w = 1.0 - smoothstep(0.45, 1.0, e);
        if (w > 0) {
          const double rl = ray_ellipsoid(o, d, Vector3d(ex, y_eye, in.nasion.z() - 14.0),
                                          Vector3d(13, 13, 13));
          if (rl > 0) rr = (1 - w) * rr + w * rl;
          const double line = y_eye - 2.0 + 0.012 * (X - ex) * (X - ex);
          rr -= 0.8 * gauss(Y - line, 0.7) * (1.0 - smoothstep(11.0, 14.0, std::abs(X - ex)));
        }
        rr += 2.5 * gauss(Y - (y_eye + 13.0), 4.0) * gauss(X - ex, 14.0);  // brow
        rr += 6.0 * gauss((X - 13.0 * side) / 6.0, 1.0) * gauss(Y - (y_sn + 4.0), 5.0);  // ala
        rr -= 2.0 * gauss(std::abs(X) - 25.0, 3.0) * gauss(Y - y_sto, 3.0);                // cheilion
      }
      // Nose: dorsum from nasion to pronasale, lobule and columella down to subnasale.
      double h = 0, w = 5;
      if (Y <= y_n && Y >= y_prn) {
        const double s = (y_n - Y) / (y_n - y_prn);
        h = np * std::pow(s, 1.3);
        w = 5.0 + 6.0 * std::pow(s, 1.5);
      } else if (Y < y_prn && Y >= y_sn) {
        const double q = (Y - y_sn) / (y_prn - y_sn);
        h = np * (0.18 + 0.82 * std::sqrt(std::max(0.0, 1.0 - (1.0 - q) * (1.0 - q))));
        w = 11.0 - 3.0 * (1.0 - q);
      } else if (Y < y_sn) {
        h = 0.18 * np * gauss(y_sn - Y, 2.5);
        w = 8.0;
      }
      const double cx = std::max(0.0, 1.0 - (X / w) * (X / w));
      rr += h * std::pow(cx, 1.5);
      // Lips, stomion, philtrum and mentolabial sulcus.
      const auto lipw = [&](double half) { return std::max(0.0, 1.0 - (X / half) * (X / half)); };
      rr += 3.0 * gauss(Y - (y_sto + 3.5), 3.0) * lipw(25);
      rr += 4.0 * gauss(Y - (y_sto - 4.5), 3.5) * lipw(23);
      rr -= 2.5 * gauss(Y - y_sto, 0.9) * lipw(25);
      rr -= 0.8 * gauss(X, 3.0) * gauss(Y - (y_sn - 6.0), 5.0);
      rr -= 1.5 * gauss(Y - (y_sto - 14.0), 3.0) * lipw(22);
      if (dil[k] > 0) rr = std::max(rr, dil[k] + 1.5);  // never inside the bone
      V[k] = o + rr * d;
    }
  // 5. The smoothing, the cranial shell and the features move the surface off the prescribed
  // thickness; a few rounds of a smooth radial correction (Gaussian RBF over ray directions,
  // interpolating each point's error) bring the bone-to-skin distance at the craniometric
  // points back to the parameters.
  struct Target {
    Vector3d bone;
    double t;
  };
  const std::vector<Target> targets{{in.nasion, st.nasion},      {in.a_point, st.mid_philtrum},
                                    {in.b_point, st.soft_b},     {in.pogonion, st.pogonion},
                                    {in.menton, st.menton},      {in.gonion_l, st.gonion},
                                    {in.gonion_r, st.gonion},    {in.zygion_l, st.zygion},
                                    {in.zygion_r, st.zygion}};
  const int nt = static_cast<int>(targets.size());
  constexpr double kSigma = 0.1;       // rad: ~10 mm on the face
  constexpr double kMaxTotalMm = 6.0;  // no vertex moves further (no horns where rays graze)
  std::vector<Vector3d> dirs(static_cast<size_t>(nt));
  std::vector<double> moved(static_cast<size_t>(n), 0.0);
  auto errors = [&] {
    Eigen::VectorXd err(nt);
    for (int t = 0; t < nt; ++t) {
      double best = 1e300;
      int arg = 0;
      for (int k = 0; k < n; ++k)
        if (const double d2 = (V[k] - targets[t].bone).squaredNorm(); d2 < best) {
          best = d2;
          arg = k;
        }
      err(t) = targets[t].t - std::sqrt(best);
      dirs[t] = (V[arg] - o).normalized();
    }
    return err;
  };
  Eigen::VectorXd err = errors();
  for (int round = 0; round < 10 && err.cwiseAbs().maxCoeff() > 0.05; ++round) {
    Eigen::MatrixXd A(nt, nt);
    for (int a = 0; a < nt; ++a)
      for (int b = 0; b < nt; ++b) {
        const double ang = std::acos(std::clamp(dirs[a].dot(dirs[b]), -1.0, 1.0));
        A(a, b) = std::exp(-(ang * ang) / (kSigma * kSigma));
      }
    // At most 3 mm per round; a round that does not lower the total error is undone.
    const Eigen::VectorXd c = A.ldlt().solve(err.cwiseMax(-3.0).cwiseMin(3.0));
    const std::vector<Vector3d> before(V);
    const std::vector<double> moved_before(moved);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int k = 0; k < n; ++k) {
      const Vector3d d = (V[k] - o).normalized();
      double dr = 0;
      for (int t = 0; t < nt; ++t) {
        const double ang = std::acos(std::clamp(d.dot(dirs[t]), -1.0, 1.0));
        dr += c(t) * std::exp(-(ang * ang) / (kSigma * kSigma));
      }
      const double total = std::clamp(moved[k] + dr, -kMaxTotalMm, kMaxTotalMm);
      double rr = (V[k] - o).norm() + (total - moved[k]);
      moved[k] = total;
      if (dil[k] > 0) rr = std::max(rr, dil[k] + 1.5);
      V[k] = o + rr * d;
    }
    const std::vector<Vector3d> dirs_before(dirs);
    const Eigen::VectorXd next = errors();
    if (next.cwiseAbs().sum() >= err.cwiseAbs().sum()) {
      V = before;
      moved = moved_before;
      dirs = dirs_before;
      break;
    }
    err = next;
  }
  std::vector<Eigen::Vector3i> F;
  F.reserve(static_cast<size_t>(2 * (na - 1) * (ne - 1)));
  for (int j = 0; j + 1 < ne; ++j)
    for (int i = 0; i + 1 < na; ++i) {
      const int a = j * na + i, b = a + 1, c = a + na + 1, dd = a + na;
      F.emplace_back(a, b, c);
      F.emplace_back(a, c, dd);
    }
  return to_mesh(V, F);
}

}  // namespace sculptor::anatomy::detail
