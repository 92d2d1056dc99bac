// MakeHuman skin textures in our face's UV layout (appearance.hpp, docs/appearance.md).
#include <spdlog/spdlog.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/learning/appearance.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor::learning {
namespace fs = std::filesystem;
using Eigen::Vector3d;

namespace {

constexpr double kMillimetresPerUnit = 100.0;  // MakeHuman's base mesh is in decimetres
// Hits this close to our surface count as skin candidates (the aligned heads differ by
// ~10 mm, the mouth cavity lies ~10-25 mm inside).
constexpr double kHitWindowMm = 30.0;

// three.js JSON 3.1 face type bits.
constexpr int kQuad = 1, kFaceMaterial = 2, kFaceUv = 4, kFaceVertexUv = 8, kFaceNormal = 16,
              kFaceVertexNormal = 32, kFaceColor = 64, kFaceVertexColor = 128;

// Body vertex with the largest value of `score` among those passing `keep`.
template <class Keep, class Score>
int best_vertex(const Eigen::MatrixX3d& V, const std::vector<bool>& body, Keep keep, Score score) {
  int best = -1;
  double s = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    if (!body[static_cast<std::size_t>(i)]) continue;
    const Vector3d p = V.row(i).transpose();
    if (!keep(p)) continue;
    if (score(p) > s) {
      s = score(p);
      best = static_cast<int>(i);
    }
  }
  return best;
}

// Landmarks by the same rules on both meshes, from eye centres (any point near each eye),
// the pronasale and the stomion height. Positions are on the mesh `V` (rows flagged `body`).
std::map<std::string, Vector3d> rule_landmarks(const Eigen::MatrixX3d& V,
                                               const std::vector<bool>& body, const Vector3d& eye_l,
                                               const Vector3d& eye_r, const Vector3d& pronasale,
                                               double stomion_y, const std::string& what) {
  std::map<std::string, Vector3d> L;
  auto need = [&](int v, const char* name) {
    SCULPTOR_CHECK(v >= 0, InvalidArgument, "{}: no vertex found for the landmark '{}'", what,
                   name);
    return Vector3d(V.row(v).transpose());
  };
  for (const auto& [name, c] :
       {std::pair{"eyelid_left", eye_l}, std::pair{"eyelid_right", eye_r}}) {
    L[name] =
        need(best_vertex(
                 V, body,
                 [&](const Vector3d& p) { return std::hypot(p.x() - c.x(), p.y() - c.y()) < 6.0; },
                 [](const Vector3d& p) { return p.z(); }),
             name);
  }
  const double eye_y = 0.5 * (L["eyelid_left"].y() + L["eyelid_right"].y());
  const double front = pronasale.z() - 45.0;
  auto midline = [&](double y0, double y1) {
    return [=](const Vector3d& p) {
      return std::abs(p.x()) < 2.5 && p.y() >= y0 && p.y() <= y1 && p.z() > front;
    };
  };
  L["soft_nasion"] = need(best_vertex(V, body, midline(eye_y - 2.0, eye_y + 14.0),
                                      [](const Vector3d& p) { return -p.z(); }),
                          "soft_nasion");
  L["pronasale"] = pronasale;
  L["stomion"] = need(best_vertex(V, body, midline(stomion_y - 2.0, stomion_y + 2.0),
                                  [](const Vector3d& p) { return p.z(); }),
                      "stomion");
  L["soft_pogonion"] = need(best_vertex(V, body, midline(stomion_y - 40.0, stomion_y - 14.0),
                                        [](const Vector3d& p) { return p.z(); }),
                            "soft_pogonion");
  return L;
}

Eigen::Vector2d angles_about(const Vector3d& q) {
  return {std::atan2(q.x(), q.z()), std::atan2(q.y(), std::hypot(q.x(), q.z()))};
}

}  // namespace

void MakeHumanMapOptions::validate() const {
  SCULPTOR_CHECK(std::isfinite(rbf_sigma_mm) && rbf_sigma_mm > 0, InvalidArgument,
                 "MakeHumanMapOptions.rbf_sigma_mm is {}, expected > 0", rbf_sigma_mm);
}

MakeHumanMesh read_makehuman_mesh(const fs::path& path) {
  const std::string ctx = path.string();
  const std::string bytes = read_file_bytes(path);
  nlohmann::json J;
  try {
    J = nlohmann::json::parse(bytes);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: not JSON: {}", ctx, e.what()));
  }
  for (const char* key : {"vertices", "faces", "uvs", "materials"})
    SCULPTOR_CHECK(J.contains(key) && J[key].is_array(), FormatError,
                   "{}: three.js JSON without a '{}' array", ctx, key);
  const std::vector<double> vs = J["vertices"].get<std::vector<double>>();
  SCULPTOR_CHECK(vs.size() % 3 == 0 && !vs.empty(), FormatError,
                 "{}: 'vertices' has {} values, expected a positive multiple of 3", ctx, vs.size());
  SCULPTOR_CHECK(!J["uvs"].empty() && J["uvs"][0].is_array(), FormatError,
                 "{}: 'uvs' has no first UV layer", ctx);
  const std::vector<double> uvs = J["uvs"][0].get<std::vector<double>>();
  const std::vector<int> fs_ = J["faces"].get<std::vector<int>>();
  const auto& mats = J["materials"];
  int body_material = -1, eye_l = -1, eye_r = -1, teeth_u = -1, teeth_l = -1;
  for (std::size_t i = 0; i < mats.size(); ++i) {
    const std::string name = mats[i].value("DbgName", "");
    const int id = static_cast<int>(i);
    if (name == "body") body_material = id;
    if (name == "helper-l-eye") eye_l = id;
    if (name == "helper-r-eye") eye_r = id;
    if (name == "helper-upper-teeth") teeth_u = id;
    if (name == "helper-lower-teeth") teeth_l = id;
  }
  SCULPTOR_CHECK(body_material >= 0 && eye_l >= 0 && eye_r >= 0 && teeth_u >= 0 && teeth_l >= 0,
                 FormatError,
                 "{}: 'materials' lacks one of body, helper-l-eye, helper-r-eye, "
                 "helper-upper-teeth, helper-lower-teeth (the MakeHuman base mesh has them)",
                 ctx);
  const Eigen::Index nv = static_cast<Eigen::Index>(vs.size() / 3);
  MakeHumanMesh out;
  out.mesh.V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
                   vs.data(), nv, 3) *
               kMillimetresPerUnit;
  out.mesh.UV = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>(
      uvs.data(), static_cast<Eigen::Index>(uvs.size() / 2), 2);
  std::vector<Eigen::Vector3i> F, Fuv;
  std::vector<bool> body(static_cast<std::size_t>(nv), false);
  std::map<int, std::pair<Vector3d, int>> centroid;  // material -> (sum, count)
  std::size_t i = 0;
  while (i < fs_.size()) {
    const int type = fs_[i++];
    const int n = (type & kQuad) ? 4 : 3;
    auto take = [&](std::size_t count) {
      SCULPTOR_CHECK(i + count <= fs_.size(), FormatError,
                     "{}: 'faces' ends inside a face record (type {} at value {})", ctx, type, i);
      const std::size_t at = i;
      i += count;
      return at;
    };
    const std::size_t v_at = take(static_cast<std::size_t>(n));
    int material = -1;
    if (type & kFaceMaterial) material = fs_[take(1)];
    if (type & kFaceUv) take(1);
    std::size_t uv_at = std::string::npos;
    if (type & kFaceVertexUv) uv_at = take(static_cast<std::size_t>(n));
    if (type & kFaceNormal) take(1);
    if (type & kFaceVertexNormal) take(static_cast<std::size_t>(n));
    if (type & kFaceColor) take(1);
    if (type & kFaceVertexColor) take(static_cast<std::size_t>(n));
    for (int c = 0; c < n; ++c)
      SCULPTOR_CHECK(fs_[v_at + c] >= 0 && fs_[v_at + c] < nv, FormatError,
                     "{}: face vertex index {} outside 0..{}", ctx, fs_[v_at + c], nv - 1);
    if (material == body_material) {
      SCULPTOR_CHECK(uv_at != std::string::npos, FormatError,
                     "{}: a body face has no per-vertex UVs (type {})", ctx, type);
      for (int c = 0; c < n; ++c)
        SCULPTOR_CHECK(fs_[uv_at + c] >= 0 && fs_[uv_at + c] < out.mesh.UV.rows(), FormatError,
                       "{}: face UV index {} outside 0..{}", ctx, fs_[uv_at + c],
                       out.mesh.UV.rows() - 1);
      for (int t = 0; t + 2 < n; ++t) {  // fan split
        F.emplace_back(fs_[v_at], fs_[v_at + t + 1], fs_[v_at + t + 2]);
        Fuv.emplace_back(fs_[uv_at], fs_[uv_at + t + 1], fs_[uv_at + t + 2]);
      }
      for (int c = 0; c < n; ++c) body[static_cast<std::size_t>(fs_[v_at + c])] = true;
    } else if (material >= 0) {
      auto& [sum, count] = centroid[material];
      if (count == 0) sum.setZero();
      for (int c = 0; c < n; ++c) {
        sum += out.mesh.V.row(fs_[v_at + c]).transpose();
        ++count;
      }
    }
  }
  SCULPTOR_CHECK(!F.empty(), FormatError, "{}: no 'body' faces", ctx);
  out.mesh.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  out.mesh.F_uv.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (std::size_t f = 0; f < F.size(); ++f) {
    out.mesh.F.row(static_cast<Eigen::Index>(f)) = F[f].transpose();
    out.mesh.F_uv.row(static_cast<Eigen::Index>(f)) = Fuv[f].transpose();
  }
  auto centre = [&](int material) {
    const auto it = centroid.find(material);
    SCULPTOR_CHECK(it != centroid.end() && it->second.second > 0, FormatError,
                   "{}: material {} has no faces", ctx, material);
    return Vector3d(it->second.first / it->second.second);
  };
  const Vector3d el = centre(eye_l), er = centre(eye_r);
  const double eye_y = 0.5 * (el.y() + er.y());
  const int prn = best_vertex(
      out.mesh.V, body,
      [&](const Vector3d& p) {
        return std::abs(p.x()) < 2.5 && p.y() < eye_y - 10 && p.y() > eye_y - 60;
      },
      [](const Vector3d& p) { return p.z(); });
  SCULPTOR_CHECK(prn >= 0, FormatError, "{}: no nose tip below the eyes", ctx);
  const double sto_y = 0.5 * (centre(teeth_u).y() + centre(teeth_l).y());
  out.landmarks =
      rule_landmarks(out.mesh.V, body, el, er, out.mesh.V.row(prn).transpose(), sto_y, ctx);
  return out;
}

std::map<std::string, Vector3d> face_alignment_landmarks(const FaceLayout& L) {
  auto at = [&](const char* name) {
    const auto it = L.landmarks.find(name);
    SCULPTOR_CHECK(it != L.landmarks.end(), InvalidArgument,
                   "appearance: the face lacks the facial landmark '{}'", name);
    return Vector3d(L.face.V.row(it->second).transpose());
  };
  const Vector3d el = 0.5 * (at("exocanthion_left") + at("endocanthion_left"));
  const Vector3d er = 0.5 * (at("exocanthion_right") + at("endocanthion_right"));
  const std::vector<bool> all(static_cast<std::size_t>(L.face.V.rows()), true);
  auto out = rule_landmarks(L.face.V, all, el, er, at("pronasale"), at("stomion").y(), "face");
  // Our own landmarks where the generator defines them.
  out["soft_nasion"] = at("soft_nasion");
  out["stomion"] = at("stomion");
  out["soft_pogonion"] = at("soft_pogonion");
  return out;
}

MakeHumanCorrespondence makehuman_correspondence(const FaceLayout& layout,
                                                 const TexelSurface& surface,
                                                 const MakeHumanMesh& mh,
                                                 const MakeHumanMapOptions& o) {
  o.validate();
  const auto ours = face_alignment_landmarks(layout);
  std::vector<std::string> names;
  for (const auto& [name, p] : ours)
    if (mh.landmarks.count(name)) names.push_back(name);
  SCULPTOR_CHECK(names.size() >= 4, InvalidArgument,
                 "makehuman_correspondence: {} shared landmarks, expected at least 4",
                 names.size());
  const auto n = static_cast<Eigen::Index>(names.size());
  Eigen::MatrixX3d src(n, 3), dst(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    src.row(i) = mh.landmarks.at(names[static_cast<std::size_t>(i)]).transpose();
    dst.row(i) = ours.at(names[static_cast<std::size_t>(i)]).transpose();
  }
  registration::ProcrustesOptions po;
  po.with_scale = true;
  const registration::SimilarityTransform T = registration::procrustes(src, dst, {}, po);
  MakeHumanCorrespondence out;
  out.width = surface.width;
  out.height = surface.height;
  out.scale = T.s;
  const Eigen::MatrixX3d aligned_lm = T.apply(src);
  out.similarity_rms_mm = std::sqrt((aligned_lm - dst).rowwise().squaredNorm().mean());
  // Gaussian RBF warp interpolating the landmark residuals (a tiny ridge keeps it stable).
  const double s2 = o.rbf_sigma_mm * o.rbf_sigma_mm;
  Eigen::MatrixXd K(n, n);
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = 0; b < n; ++b)
      K(a, b) = std::exp(-(aligned_lm.row(a) - aligned_lm.row(b)).squaredNorm() / (2 * s2));
  K.diagonal().array() += 1e-6;
  const Eigen::MatrixXd Wrbf = K.ldlt().solve(Eigen::MatrixXd(dst - aligned_lm));
  Eigen::MatrixX3d V = T.apply(mh.mesh.V);
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    Eigen::RowVector3d d = Eigen::RowVector3d::Zero();
    for (Eigen::Index a = 0; a < n; ++a)
      d += std::exp(-(V.row(v) - aligned_lm.row(a)).squaredNorm() / (2 * s2)) * Wrbf.row(a);
    V.row(v) += d;
  }
  // Only the head's UV island is skin we want: the mouth cavity, for one, is body material
  // too but has islands of its own (the red ovals of the maps). Flood fill over triangles
  // that share a UV vertex, from a triangle at the nose tip.
  std::vector<char> head_island(static_cast<std::size_t>(mh.mesh.F.rows()), 0);
  {
    Eigen::Index nose_v = 0;
    (mh.mesh.V.rowwise() - mh.landmarks.at("pronasale").transpose())
        .rowwise()
        .squaredNorm()
        .minCoeff(&nose_v);
    std::vector<std::vector<int>> by_uv(static_cast<std::size_t>(mh.mesh.UV.rows()));
    int seed = -1;
    for (Eigen::Index f = 0; f < mh.mesh.F.rows(); ++f)
      for (int c = 0; c < 3; ++c) {
        by_uv[static_cast<std::size_t>(mh.mesh.F_uv(f, c))].push_back(static_cast<int>(f));
        if (mh.mesh.F(f, c) == nose_v) seed = static_cast<int>(f);
      }
    SCULPTOR_CHECK(seed >= 0, InvalidArgument,
                   "makehuman_correspondence: no triangle at the nose tip");
    std::vector<int> stack{seed};
    head_island[static_cast<std::size_t>(seed)] = 1;
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      for (int c = 0; c < 3; ++c)
        for (int g : by_uv[static_cast<std::size_t>(mh.mesh.F_uv(f, c))])
          if (!head_island[static_cast<std::size_t>(g)]) {
            head_island[static_cast<std::size_t>(g)] = 1;
            stack.push_back(g);
          }
    }
  }
  // Triangles binned by their angular extent about the face centre.
  const Vector3d centre = anatomy::face_uv_centre();  // the radial graph's origin
  constexpr int kBins = 180;
  constexpr double kAzLo = -2.0, kAzHi = 2.0, kElLo = -1.6, kElHi = 1.4;  // radians
  std::vector<std::vector<int>> bins(kBins * kBins);
  auto bin_of = [&](double a, double lo, double hi) {
    return std::clamp(static_cast<int>((a - lo) / (hi - lo) * kBins), 0, kBins - 1);
  };
  Eigen::MatrixX2d ang(V.rows(), 2);
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    ang.row(v) = angles_about(V.row(v).transpose() - centre).transpose();
  for (Eigen::Index f = 0; f < mh.mesh.F.rows(); ++f) {
    double a0 = 1e9, a1 = -1e9, e0 = 1e9, e1 = -1e9;
    bool near = true;
    for (int c = 0; c < 3; ++c) {
      const int v = mh.mesh.F(f, c);
      a0 = std::min(a0, ang(v, 0));
      a1 = std::max(a1, ang(v, 0));
      e0 = std::min(e0, ang(v, 1));
      e1 = std::max(e1, ang(v, 1));
      near = near && (V.row(v).transpose() - centre).norm() < 260.0;
    }
    if (!head_island[static_cast<std::size_t>(f)] || !near || a1 - a0 > 1.0 || a0 > kAzHi ||
        a1 < kAzLo || e0 > kElHi || e1 < kElLo)
      continue;
    for (int bj = bin_of(e0, kElLo, kElHi); bj <= bin_of(e1, kElLo, kElHi); ++bj)
      for (int bi = bin_of(a0, kAzLo, kAzHi); bi <= bin_of(a1, kAzLo, kAzHi); ++bi)
        bins[static_cast<std::size_t>(bj) * kBins + bi].push_back(static_cast<int>(f));
  }
  const Eigen::Index texels = Eigen::Index{surface.width} * surface.height;
  out.mh_uv = Eigen::MatrixX2f::Zero(texels, 2);
  std::vector<char> valid(static_cast<std::size_t>(texels), 0);  // not vector<bool>: threads
  std::size_t covered = 0, hit = 0;
#pragma omp parallel for schedule(dynamic, 256) reduction(+ : covered, hit)
  for (Eigen::Index t = 0; t < texels; ++t) {
    if (!surface.covered[static_cast<std::size_t>(t)]) continue;
    ++covered;
    const Vector3d p = surface.points.row(t).transpose() - centre;
    const double r = p.norm();
    if (!(r > 1e-9)) continue;
    const Vector3d d = p / r;
    const Eigen::Vector2d a = angles_about(d);
    const auto& cand = bins[static_cast<std::size_t>(bin_of(a.y(), kElLo, kElHi)) * kBins +
                            bin_of(a.x(), kAzLo, kAzHi)];
    double best = std::numeric_limits<double>::infinity();
    Eigen::Vector2d best_uv = Eigen::Vector2d::Zero();
    for (int f : cand) {
      // Moller-Trumbore from the centre along d.
      const Vector3d v0 = V.row(mh.mesh.F(f, 0)).transpose() - centre;
      const Vector3d e1 = V.row(mh.mesh.F(f, 1)).transpose() - centre - v0;
      const Vector3d e2 = V.row(mh.mesh.F(f, 2)).transpose() - centre - v0;
      const Vector3d pv = d.cross(e2);
      const double det = e1.dot(pv);
      if (std::abs(det) < 1e-12) continue;
      const double inv = 1.0 / det;
      const Vector3d tv = -v0;
      const double bu = tv.dot(pv) * inv;
      if (bu < 0 || bu > 1) continue;
      const Vector3d qv = tv.cross(e1);
      const double bv = d.dot(qv) * inv;
      if (bv < 0 || bu + bv > 1) continue;
      const double dist = e2.dot(qv) * inv;
      if (dist <= 0) continue;
      // The skin is the outermost surface along the ray (inside lie the mouth and nostrils);
      // far beyond our surface lie shoulders and chest. Score: outermost within the window,
      // else nearest to our surface.
      const double off = std::abs(dist - r);
      const double score = off < kHitWindowMm ? -dist : off;
      if (score >= best) continue;
      best = score;
      best_uv = (1 - bu - bv) * mh.mesh.UV.row(mh.mesh.F_uv(f, 0)).transpose() +
                bu * mh.mesh.UV.row(mh.mesh.F_uv(f, 1)).transpose() +
                bv * mh.mesh.UV.row(mh.mesh.F_uv(f, 2)).transpose();
    }
    if (std::isfinite(best)) {
      out.mh_uv.row(t) = best_uv.cast<float>().transpose();
      valid[static_cast<std::size_t>(t)] = 1;
      ++hit;
    }
  }
  out.valid.assign(valid.begin(), valid.end());
  out.coverage = covered > 0 ? static_cast<double>(hit) / static_cast<double>(covered) : 0.0;
  return out;
}

namespace {

// Fills the pixels flagged `hole` by repeated averaging of their known 4-neighbours
// (a membrane / Laplace fill, enough for a smooth skin background).
void diffuse_fill(std::vector<float>& rgb, int W, int H, std::vector<bool> hole) {
  for (int pass = 0; pass < 4 * (W + H); ++pass) {
    bool any = false;
    std::vector<bool> next = hole;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * W + x;
        if (!hole[p]) continue;
        float sum[3] = {0, 0, 0};
        int count = 0;
        const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
          const std::size_t q = static_cast<std::size_t>(ny[k]) * W + nx[k];
          if (hole[q]) continue;
          for (int c = 0; c < 3; ++c) sum[c] += rgb[3 * q + c];
          ++count;
        }
        if (count == 0) {
          any = true;
          continue;
        }
        for (int c = 0; c < 3; ++c) rgb[3 * p + c] = sum[c] / static_cast<float>(count);
        next[p] = false;
      }
    hole.swap(next);
    if (!any) break;
  }
}

}  // namespace

Image remove_makehuman_watermark(const Image& img) {
  SCULPTOR_CHECK(img.width >= 64 && img.height >= 64, InvalidArgument,
                 "remove_makehuman_watermark: image {}x{}, expected at least 64x64", img.width,
                 img.height);
  // The vertical "(c)MakeHuman.org" / "PUBLIC DOMAIN MAKEHUMAN.ORG" text: within x in
  // [478, 512), y in [372, 512) of a 512 x 512 map (checked on the 18 textures).
  const int x0 = img.width * 478 / 512, y0 = img.height * 372 / 512;
  const int W = img.width, H = img.height;
  std::vector<float> rgb(static_cast<std::size_t>(W) * H * 3);
  std::vector<bool> hole(static_cast<std::size_t>(W) * H, false);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * W + x;
      for (int c = 0; c < 3; ++c) rgb[3 * p + c] = img.rgba[4 * p + c] / 255.0f;
      hole[p] = x >= x0 && y >= y0;
    }
  diffuse_fill(rgb, W, H, hole);
  Image out = img;
  for (std::size_t p = 0; p < static_cast<std::size_t>(W) * H; ++p)
    for (int c = 0; c < 3; ++c) out.rgba[4 * p + c] = to_u8(rgb[3 * p + c]);
  return out;
}

UvTexture sample_makehuman(const MakeHumanCorrespondence& map, const Image& img) {
  SCULPTOR_CHECK(img.width > 1 && img.height > 1, InvalidArgument,
                 "sample_makehuman: image {}x{}, expected at least 2x2", img.width, img.height);
  const int W = map.width, H = map.height;
  std::vector<float> rgb(static_cast<std::size_t>(W) * H * 3, 0.0f);
  std::vector<bool> hole(static_cast<std::size_t>(W) * H, true);
  for (std::size_t t = 0; t < hole.size(); ++t) {
    if (!map.valid[t]) continue;
    const double x = map.mh_uv(static_cast<Eigen::Index>(t), 0) * img.width - 0.5;
    const double y = (1.0 - map.mh_uv(static_cast<Eigen::Index>(t), 1)) * img.height - 0.5;
    const int xi = std::clamp(static_cast<int>(std::floor(x)), 0, img.width - 2);
    const int yi = std::clamp(static_cast<int>(std::floor(y)), 0, img.height - 2);
    const double fx = std::clamp(x - xi, 0.0, 1.0), fy = std::clamp(y - yi, 0.0, 1.0);
    for (int c = 0; c < 3; ++c) {
      const double v =
          (1 - fx) * (1 - fy) * img.pixel(xi, yi)[c] + fx * (1 - fy) * img.pixel(xi + 1, yi)[c] +
          (1 - fx) * fy * img.pixel(xi, yi + 1)[c] + fx * fy * img.pixel(xi + 1, yi + 1)[c];
      rgb[3 * t + c] = static_cast<float>(v / 255.0);
    }
    hole[t] = false;
  }
  diffuse_fill(rgb, W, H, hole);
  UvTexture out;
  out.width = W;
  out.height = H;
  out.rgb = Eigen::Map<const Eigen::VectorXf>(rgb.data(), static_cast<Eigen::Index>(rgb.size()));
  return out;
}

std::vector<fs::path> makehuman_texture_files(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.find("_diffuse") != std::string::npos &&
        e.path().extension() == ".png")
      out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace sculptor::learning
