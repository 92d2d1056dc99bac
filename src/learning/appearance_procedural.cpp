// Procedural skin textures and variation in the face's UV layout (appearance.hpp). Features
// are placed in millimetres on the face's 3-D texel surface, by the facial landmarks, so a
// freckle or a brow has the same size wherever the layout puts more or fewer texels.
#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/learning/appearance.hpp"

namespace sculptor::learning {
namespace {
using Eigen::Vector3d;

double smooth01(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}
double gauss2(double d2, double s) {
  return std::exp(-d2 / (2 * s * s));
}

std::uint64_t mix(std::uint64_t x) {  // splitmix64 finaliser
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double hash01(std::uint64_t seed, int i, int j, int k, int salt) {
  std::uint64_t h = mix(seed ^ mix(static_cast<std::uint64_t>(salt) + 0x51ULL));
  h = mix(h ^ static_cast<std::uint64_t>(static_cast<std::uint32_t>(i)));
  h = mix(h ^ (static_cast<std::uint64_t>(static_cast<std::uint32_t>(j)) << 21));
  h = mix(h ^ (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k)) << 42));
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

// Trilinear value noise in [-1, 1] with cell size `cell` mm.
double value_noise(const Vector3d& p, double cell, std::uint64_t seed, int salt) {
  const Vector3d q = p / cell;
  const int i = static_cast<int>(std::floor(q.x())), j = static_cast<int>(std::floor(q.y())),
            k = static_cast<int>(std::floor(q.z()));
  const double fx = smooth01(0, 1, q.x() - i), fy = smooth01(0, 1, q.y() - j),
               fz = smooth01(0, 1, q.z() - k);
  double v = 0;
  for (int c = 0; c < 8; ++c) {
    const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
    const double w = (di ? fx : 1 - fx) * (dj ? fy : 1 - fy) * (dk ? fz : 1 - fz);
    v += w * (2 * hash01(seed, i + di, j + dj, k + dk, salt) - 1);
  }
  return v;
}

// Darkening of freckles at p in [0, 1]: one candidate spot per 2.5 mm cell.
double freckle(const Vector3d& p, double density, std::uint64_t seed) {
  constexpr double kCell = 2.5;
  const Vector3d q = p / kCell;
  const int i0 = static_cast<int>(std::floor(q.x())), j0 = static_cast<int>(std::floor(q.y())),
            k0 = static_cast<int>(std::floor(q.z()));
  double dark = 0;
  for (int i = i0 - 1; i <= i0 + 1; ++i)
    for (int j = j0 - 1; j <= j0 + 1; ++j)
      for (int k = k0 - 1; k <= k0 + 1; ++k) {
        if (hash01(seed, i, j, k, 7) >= density) continue;
        const Vector3d c =
            kCell * Vector3d(i + hash01(seed, i, j, k, 8), j + hash01(seed, i, j, k, 9),
                             k + hash01(seed, i, j, k, 10));
        const double r = 0.45 + 0.6 * hash01(seed, i, j, k, 11);
        dark = std::max(dark,
                        (0.5 + 0.5 * hash01(seed, i, j, k, 12)) * gauss2((p - c).squaredNorm(), r));
      }
  return dark;
}

// Region weights of one texel, in [0, 1].
struct Regions {
  double lips = 0, brows = 0, lash_line = 0, flush = 0, freckle_zone = 0, beard = 0;
};

struct Anchors {
  Vector3d eye_l, eye_r, exo_l, exo_r, endo_l, endo_r, prn, sn, sto, ch_l, ch_r, pog, me;
};

Anchors anchors_of(const FaceLayout& L) {
  auto at = [&](const char* name) {
    const auto it = L.landmarks.find(name);
    SCULPTOR_CHECK(it != L.landmarks.end(), InvalidArgument,
                   "procedural skin: the face lacks the facial landmark '{}'", name);
    return Vector3d(L.face.V.row(it->second).transpose());
  };
  Anchors a;
  a.exo_l = at("exocanthion_left");
  a.exo_r = at("exocanthion_right");
  a.endo_l = at("endocanthion_left");
  a.endo_r = at("endocanthion_right");
  a.eye_l = 0.5 * (a.exo_l + a.endo_l);
  a.eye_r = 0.5 * (a.exo_r + a.endo_r);
  a.prn = at("pronasale");
  a.sn = at("subnasale");
  a.sto = at("stomion");
  a.ch_l = at("cheilion_left");
  a.ch_r = at("cheilion_right");
  a.pog = at("soft_pogonion");
  a.me = at("soft_menton");
  return a;
}

Regions regions_at(const Anchors& a, const Vector3d& p) {
  Regions r;
  const bool front = p.z() > a.prn.z() - 70.0;
  if (!front) return r;
  // Lips: an ellipse between the corners, the vermilion ~8 mm above and ~10 mm below the
  // stomion (adult means; the labrale landmarks are profile extremes, not vermilion borders).
  const double half_w = 0.5 * std::abs(a.ch_l.x() - a.ch_r.x()) + 1.0;
  constexpr double up = 8.0, down = 10.0;
  const double dy = p.y() - a.sto.y();
  const double e = std::pow(p.x() / half_w, 2) + std::pow(dy / (dy > 0 ? up : down), 2);
  if (p.z() > a.sto.z() - 20.0) r.lips = 1.0 - smooth01(0.75, 1.0, e);
  // Brows: an arc ~11 mm above each eye; the lash line at the eye line (closed lids).
  for (const auto& [eye, exo, endo] :
       {std::array{a.eye_l, a.exo_l, a.endo_l}, std::array{a.eye_r, a.exo_r, a.endo_r}}) {
    const double w = 0.5 * std::abs(exo.x() - endo.x());
    const double t = (p.x() - eye.x()) / (w + 6.0);
    if (std::abs(t) < 1.0 && p.z() > eye.z() - 25.0) {
      const double yb = eye.y() + 10.0 + 2.5 * (1 - t * t) - 2.0 * t * (eye.x() > 0 ? 1 : -1);
      r.brows = std::max(
          r.brows, gauss2(std::pow(p.y() - yb, 2), 2.2) * (1 - smooth01(0.7, 1.0, std::abs(t))));
    }
    const double tl = (p.x() - eye.x()) / w;
    if (std::abs(tl) < 1.0 && p.z() > eye.z() - 15.0)
      r.lash_line = std::max(r.lash_line, gauss2(std::pow(p.y() - eye.y() + 0.5, 2), 0.8) *
                                              (1 - smooth01(0.6, 1.0, std::abs(tl))));
  }
  // Flush of cheeks, nose and chin; freckles over nose and cheeks.
  const Vector3d cheek_l(a.eye_l.x() + 6, a.prn.y() - 6, 0),
      cheek_r(a.eye_r.x() - 6, a.prn.y() - 6, 0);
  auto xy2 = [&](const Vector3d& c) {
    return std::pow(p.x() - c.x(), 2) + std::pow(p.y() - c.y(), 2);
  };
  const double cheeks = std::max(gauss2(xy2(cheek_l), 14.0), gauss2(xy2(cheek_r), 14.0));
  const double nose = gauss2((p - a.prn).squaredNorm(), 9.0);
  r.flush = std::min(1.0, cheeks + 0.8 * nose + 0.5 * gauss2((p - a.pog).squaredNorm(), 10.0));
  r.freckle_zone =
      std::min(1.0, 0.03 + std::max(gauss2(xy2(cheek_l), 20.0), gauss2(xy2(cheek_r), 20.0)) +
                        gauss2(xy2(0.5 * (a.prn + a.sn)), 14.0));
  // Beard shadow: upper lip to under the chin, cheeks below the zygoma, not on the lips.
  const double below_nose = 1.0 - smooth01(a.sn.y() - 6.0, a.sn.y() - 1.0, p.y());
  const double above_neck = smooth01(a.me.y() - 30.0, a.me.y() - 10.0, p.y());
  const double jaw_side = 1.0 - smooth01(55.0, 70.0, std::abs(p.x()));
  const double cheek_line =
      1.0 - smooth01(a.sto.y() + 8.0, a.sn.y() + 4.0, p.y() + 0.2 * std::abs(p.x()));
  r.beard = std::max(0.0, below_nose * above_neck * jaw_side *
                                  std::max(cheek_line, std::abs(p.x()) < 22 ? 1.0 : 0.0) -
                              r.lips);
  return r;
}

// Base tone by melanin: a palette from very light to very dark skin (sRGB).
Vector3d base_tone(double melanin) {
  static const std::array<Vector3d, 5> kPalette = {
      Vector3d(0.96, 0.82, 0.74), Vector3d(0.89, 0.70, 0.58), Vector3d(0.74, 0.53, 0.39),
      Vector3d(0.52, 0.35, 0.24), Vector3d(0.33, 0.21, 0.14)};
  const double t = std::clamp(melanin, 0.0, 1.0) * (kPalette.size() - 1);
  const int i = std::min(static_cast<int>(t), static_cast<int>(kPalette.size()) - 2);
  return kPalette[static_cast<std::size_t>(i)] * (1 - (t - i)) +
         kPalette[static_cast<std::size_t>(i) + 1] * (t - i);
}

void check_inputs(const FaceLayout& L, const TexelSurface& s) {
  SCULPTOR_CHECK(s.width > 0 && s.points.rows() == Eigen::Index{s.width} * s.height,
                 InvalidArgument, "procedural skin: texel surface {}x{} has {} points", s.width,
                 s.height, s.points.rows());
  (void)L;
}

// The variation applied to one texel colour c at point p.
Vector3d vary(Vector3d c, const Vector3d& p, const Regions& r, const SkinVariation& v) {
  c = c.cwiseProduct(Vector3d((-v.tone_shift * Vector3d(0.6, 0.9, 1.2)).array().exp()));
  c = c.cwiseProduct(Vector3d::Ones() + v.redness * r.flush * Vector3d(0.10, -0.16, -0.13));
  if (v.mottling > 0) {
    const double n =
        value_noise(p, 9.0, v.noise_seed, 1) + 0.5 * value_noise(p, 3.0, v.noise_seed, 2);
    c *= 1.0 + 0.16 * v.mottling * n;
  }
  if (v.freckles > 0) {
    const double f = freckle(p, 0.35 * v.freckles * r.freckle_zone, v.noise_seed);
    c = c.cwiseProduct(Vector3d::Ones() - f * Vector3d(0.22, 0.32, 0.40));
  }
  c = c.cwiseProduct(Vector3d::Ones() + v.lip_tint * r.lips * Vector3d(0.05, -0.18, -0.14));
  c *= std::exp(-0.6 * v.brow_darkness * r.brows);
  c = c.cwiseProduct(Vector3d::Ones() - v.beard_shadow * r.beard * Vector3d(0.22, 0.20, 0.15));
  return c.cwiseMax(0.0).cwiseMin(1.0);
}

}  // namespace

SkinVariation sample_skin_variation(std::uint64_t seed, bool procedural) {
  std::mt19937_64 rng(mix(seed));
  std::uniform_real_distribution<double> u01(0, 1), u11(-1, 1);
  SkinVariation v;
  // Tone spread about that of the MakeHuman maps: a wider one makes the first component
  // (overall brightness) swallow the variance of everything else.
  v.melanin = procedural ? 0.05 + 0.65 * u01(rng) : 0.3;
  v.tone_shift = procedural ? 0.0 : 0.2 * u11(rng);
  v.redness = std::pow(u01(rng), 1.5);
  v.freckles = u01(rng) < 0.4 ? 0.0 : u01(rng);
  v.mottling = u01(rng);
  v.lip_tint = u11(rng);
  v.brow_darkness = u11(rng);
  v.beard_shadow = u01(rng) < 0.5 ? 0.0 : u01(rng);
  v.noise_seed = mix(seed + 17);
  return v;
}

UvTexture procedural_texture(const FaceLayout& L, const TexelSurface& s, const SkinVariation& v) {
  check_inputs(L, s);
  const Anchors a = anchors_of(L);
  UvTexture t;
  t.width = s.width;
  t.height = s.height;
  t.rgb.resize(3 * s.points.rows());
  const Vector3d tone = base_tone(v.melanin);
  const Vector3d lip = tone.cwiseProduct(Vector3d(0.86, 0.60, 0.60));
  const Vector3d hair = tone.cwiseProduct(Vector3d(0.45, 0.40, 0.38));
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < s.points.rows(); ++i) {
    const Vector3d p = s.points.row(i).transpose();
    const Regions r = regions_at(a, p);
    Vector3d c = tone;
    c = c * (1 - 0.75 * r.lips) + lip * 0.75 * r.lips;
    c = c * (1 - 0.65 * r.brows) + hair * 0.65 * r.brows;
    c *= 1.0 - 0.35 * r.lash_line;
    t.rgb.segment<3>(3 * i) = vary(c, p, r, v).cast<float>();
  }
  return t;
}

UvTexture vary_texture(const UvTexture& base, const FaceLayout& L, const TexelSurface& s,
                       const SkinVariation& v) {
  check_inputs(L, s);
  SCULPTOR_CHECK(base.width == s.width && base.height == s.height, InvalidArgument,
                 "vary_texture: texture {}x{} and texel surface {}x{} differ", base.width,
                 base.height, s.width, s.height);
  const Anchors a = anchors_of(L);
  UvTexture t = base;
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < s.points.rows(); ++i) {
    const Vector3d p = s.points.row(i).transpose();
    t.rgb.segment<3>(3 * i) =
        vary(base.rgb.segment<3>(3 * i).cast<double>(), p, regions_at(a, p), v).cast<float>();
  }
  return t;
}

}  // namespace sculptor::learning
