#include "sculptor/render/render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "corner_normals.hpp"
#include "legend.hpp"
#include "rasterizer.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/render/text.hpp"

namespace sculptor {

namespace {

constexpr int kMaxImageSide = 16384;

std::string item_label(const std::vector<RenderItem>& items, std::size_t i) {
  return items[i].name.empty() ? fmt::format("item {}", i)
                               : fmt::format("item {} '{}'", i, items[i].name);
}

bool in_unit_range(const Eigen::Vector3d& c) {
  return c.allFinite() && c.minCoeff() >= 0.0 && c.maxCoeff() <= 1.0;
}

}  // namespace

void validate_scene(const std::vector<RenderItem>& items) {
  std::int64_t total_faces = 0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const RenderItem& item = items[i];
    const TriMesh& m = item.mesh;
    const std::string label = item_label(items, i);
    for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
      SCULPTOR_CHECK(m.V.row(v).allFinite(), InvalidArgument,
                     "render: {}: vertex {} is ({}, {}, {}), expected finite coordinates (mm)",
                     label, v, m.V(v, 0), m.V(v, 1), m.V(v, 2));
    }
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        SCULPTOR_CHECK(m.F(f, k) >= 0 && m.F(f, k) < m.V.rows(), InvalidArgument,
                       "render: {}: face {} corner {} is vertex {}, expected an index in [0, {})",
                       label, f, k, m.F(f, k), m.V.rows());
      }
    }
    SCULPTOR_CHECK(std::isfinite(item.opacity) && item.opacity > 0.0 && item.opacity <= 1.0,
                   InvalidArgument, "render: {}: opacity is {}, expected a value in (0, 1]", label,
                   item.opacity);
    SCULPTOR_CHECK(in_unit_range(item.color), InvalidArgument,
                   "render: {}: color is ({}, {}, {}), expected RGB components in [0, 1]", label,
                   item.color.x(), item.color.y(), item.color.z());
    if (item.use_vertex_colors) {
      SCULPTOR_CHECK(m.colors.rows() == m.V.rows(), InvalidArgument,
                     "render: {}: use_vertex_colors is set but mesh.colors has {} rows, expected "
                     "{} (one per vertex)",
                     label, m.colors.rows(), m.V.rows());
    }
    if (item.texture.width > 0 || item.texture.height > 0) {
      SCULPTOR_CHECK(item.texture.width > 0 && item.texture.height > 0 &&
                         item.texture.rgba.size() ==
                             std::size_t{4} * item.texture.width * item.texture.height,
                     InvalidArgument, "render: {}: texture is {}x{} with {} bytes, expected {}",
                     label, item.texture.width, item.texture.height, item.texture.rgba.size(),
                     std::size_t{4} * item.texture.width * item.texture.height);
      const bool per_corner = m.F_uv.rows() > 0;
      SCULPTOR_CHECK(per_corner ? m.F_uv.rows() == m.F.rows() : m.UV.rows() == m.V.rows(),
                     InvalidArgument,
                     "render: {}: a texture needs mesh.UV per vertex ({} UVs for {} vertices) or "
                     "F_uv per triangle ({} rows for {} triangles)",
                     label, m.UV.rows(), m.V.rows(), m.F_uv.rows(), m.F.rows());
      if (per_corner) {
        SCULPTOR_CHECK(m.F_uv.minCoeff() >= 0 && m.F_uv.maxCoeff() < m.UV.rows(),
                       InvalidArgument, "render: {}: F_uv indexes UV {}..{}, expected 0..{}",
                       label, m.F_uv.minCoeff(), m.F_uv.maxCoeff(), m.UV.rows() - 1);
      }
      SCULPTOR_CHECK(m.UV.allFinite(), InvalidArgument, "render: {}: mesh.UV has NaN or Inf",
                     label);
    }
    if (item.scalars.size() > 0) {
      SCULPTOR_CHECK(item.scalars.size() == m.V.rows(), InvalidArgument,
                     "render: {}: scalars has {} values, expected {} (one per vertex)", label,
                     item.scalars.size(), m.V.rows());
      for (Eigen::Index v = 0; v < item.scalars.size(); ++v) {
        SCULPTOR_CHECK(std::isfinite(item.scalars[v]), InvalidArgument,
                       "render: {}: scalars[{}] is {}, expected a finite value (drop or fill "
                       "vertices without data before rendering)",
                       label, v, item.scalars[v]);
      }
    }
    if (item.scalar_range) {
      const ScalarRange& r = *item.scalar_range;
      SCULPTOR_CHECK(std::isfinite(r.lo) && std::isfinite(r.hi) && r.lo < r.hi, InvalidArgument,
                     "render: {}: scalar_range is [{}, {}], expected finite lo < hi", label, r.lo,
                     r.hi);
    }
    total_faces += m.F.rows();
  }
  SCULPTOR_CHECK(total_faces > 0, InvalidArgument,
                 "render: the scene has no triangles ({} items), expected at least one",
                 items.size());
}

namespace {

ScalarRange resolved_range(const RenderItem& item) {
  return item.scalar_range ? *item.scalar_range : scalar_range_of(item.scalars, item.colormap);
}

std::optional<detail::LegendSpec> legend_of(const std::vector<RenderItem>& items,
                                            const RenderOptions& options) {
  if (!options.draw_legend) return std::nullopt;
  for (const RenderItem& item : items) {
    if (item.scalars.size() > 0) {
      return detail::LegendSpec{item.colormap, resolved_range(item), item.scalar_label};
    }
  }
  return std::nullopt;
}

Eigen::Vector3d text_color_for(const RenderOptions& options) {
  if (options.text_color.minCoeff() >= 0.0) return options.text_color;
  const double luminance = 0.2126 * options.background.x() + 0.7152 * options.background.y() +
                           0.0722 * options.background.z();
  return luminance < 0.5 ? Eigen::Vector3d::Ones() : Eigen::Vector3d::Zero();
}

// What shading needs of one item, in the model frame.
struct ItemShading {
  const RenderItem* item = nullptr;
  Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> normals;  // per corner
  ScalarRange range;
  bool has_scalars = false;
};

struct CameraBasis {
  Eigen::Vector3d eye, right, up, toward_eye;  // toward_eye = -forward
};

CameraBasis camera_basis(const Camera& camera) {
  CameraBasis b;
  b.eye = camera.eye;
  b.toward_eye = (camera.eye - camera.target).normalized();
  b.right = camera.up.cross(b.toward_eye).normalized();
  b.up = b.toward_eye.cross(b.right);
  return b;
}

struct Scene {
  std::vector<ItemShading> items;
  std::vector<int> face_item;    // global face -> item
  std::vector<int> face_offset;  // item -> first global face
  CameraBasis basis;
  Eigen::Vector3d key_light;  // unit, model frame, toward the light
  Lighting lighting;
  double specular_cutoff = 0.0;  // cos(n, h) below which pow(cos, shininess) < 1/1024
};

struct Rgba {
  float r = 0, g = 0, b = 0, a = 0;  // premultiplied
};

double clamp01(double v) {
  return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v);
}

// Bilinear sample at (u, v), v up (row 0 of the image is v = 1); clamped at the borders.
Eigen::Vector3d sample_texture(const Image& t, const Eigen::Vector2d& uv) {
  const double x = std::clamp(uv.x() * t.width - 0.5, 0.0, t.width - 1.0);
  const double y = std::clamp((1.0 - uv.y()) * t.height - 0.5, 0.0, t.height - 1.0);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, t.width - 1), y1 = std::min(y0 + 1, t.height - 1);
  const double fx = x - x0, fy = y - y0;
  Eigen::Vector3d c;
  for (int k = 0; k < 3; ++k)
    c[k] = ((1 - fx) * (1 - fy) * t.pixel(x0, y0)[k] + fx * (1 - fy) * t.pixel(x1, y0)[k] +
            (1 - fx) * fy * t.pixel(x0, y1)[k] + fx * fy * t.pixel(x1, y1)[k]) /
           255.0;
  return c;
}

// Colour of the surface of global face `face` at barycentric (b0, b1, 1 - b0 - b1).
Eigen::Vector3d shade(const Scene& scene, int face, float b0f, float b1f) {
  const int item_index = scene.face_item[face];
  const ItemShading& s = scene.items[item_index];
  const RenderItem& item = *s.item;
  const TriMesh& m = item.mesh;
  const int f = face - scene.face_offset[item_index];
  const int i0 = m.F(f, 0), i1 = m.F(f, 1), i2 = m.F(f, 2);
  const double b0 = b0f, b1 = b1f, b2 = 1.0 - b0 - b1;

  Eigen::Vector3d albedo;
  if (s.has_scalars) {
    const double value = b0 * item.scalars[i0] + b1 * item.scalars[i1] + b2 * item.scalars[i2];
    albedo = colormap_color(item.colormap, normalized_scalar(value, s.range));
  } else if (item.texture.width > 0) {
    const auto uv_of = [&](int c) -> Eigen::Vector2d {
      return m.UV.row(m.F_uv.rows() > 0 ? m.F_uv(f, c) : m.F(f, c)).transpose();
    };
    const Eigen::Vector2d uv = b0 * uv_of(0) + b1 * uv_of(1) + b2 * uv_of(2);
    albedo = sample_texture(item.texture, uv);
  } else if (item.use_vertex_colors) {
    albedo = (b0 * m.colors.row(i0).cast<double>() + b1 * m.colors.row(i1).cast<double>() +
              b2 * m.colors.row(i2).cast<double>())
                 .transpose() /
             255.0;
  } else {
    albedo = item.color;
  }
  const Lighting& light = scene.lighting;
  if (!light.enabled) return albedo;

  const Eigen::Vector3d p = b0 * m.V.row(i0) + b1 * m.V.row(i1) + b2 * m.V.row(i2);
  Eigen::Vector3d to_eye = scene.basis.eye - p;
  const double eye_distance = to_eye.norm();
  to_eye = eye_distance > 0 ? Eigen::Vector3d(to_eye / eye_distance) : scene.basis.toward_eye;
  // Front or back is the triangle's own orientation; the interpolated normal only shades.
  const Eigen::Vector3d face_normal =
      (m.V.row(i1) - m.V.row(i0)).cross(m.V.row(i2) - m.V.row(i0)).transpose();
  const bool back_facing = face_normal.dot(to_eye) < 0.0;
  const auto cn = s.normals.row(f);
  Eigen::Vector3d n = b0 * cn.segment<3>(0) + b1 * cn.segment<3>(3) + b2 * cn.segment<3>(6);
  double n_len = n.norm();
  if (!(n_len > 1e-12)) {
    // Corner normals cancel (a degenerate fan): fall back to the face normal.
    n = face_normal;
    n_len = n.norm();
    if (!(n_len > 0)) {
      n = back_facing ? Eigen::Vector3d(-to_eye) : to_eye;
      n_len = 1.0;
    }
  }
  n /= n_len;
  double back = 1.0;
  if (back_facing) {
    n = -n;  // two-sided lighting: the inside of an open surface is lit like its outside
    back = light.back_face_brightness;
  }
  const Eigen::Vector3d& head = scene.basis.toward_eye;
  const Eigen::Vector3d& key = scene.key_light;
  const double diffuse = light.ambient + light.headlight * std::max(0.0, n.dot(head)) +
                         light.key * std::max(0.0, n.dot(key));
  double specular = 0.0;
  if (light.specular > 0.0) {
    // Below the cutoff a highlight adds less than 1/1024 of its weight: skip the pow().
    for (const Eigen::Vector3d* l : {&head, &key}) {
      const double c = n.dot((*l + to_eye).normalized());
      if (c > scene.specular_cutoff) specular += std::pow(c, light.shininess);
    }
    specular *= light.specular;
  }
  return (back * diffuse) * albedo + Eigen::Vector3d::Constant(back * specular);
}

// Buffers of one band of sample rows: the nearest accepted fragment per sample, and colours.
struct BandBuffers {
  std::vector<float> depth;
  std::vector<int> face;
  std::vector<float> b0, b1;
  std::vector<Rgba> color;
  // Translucent passes only.
  std::vector<float> opaque_depth, peeled, transmittance;
  std::vector<Rgba> accumulated;

  void reset_fragments(std::size_t n) {
    depth.assign(n, std::numeric_limits<float>::infinity());
    face.assign(n, -1);
    b0.resize(n);
    b1.resize(n);
  }
};

// Triangle indices per band of rows (a triangle is listed in every band it reaches), in the
// order of `triangles`, so that ties and blending never depend on how bands are scheduled.
std::vector<std::vector<int>> bin_by_band(const std::vector<detail::ScreenTriangle>& triangles,
                                          int band_rows, int bands) {
  std::vector<std::vector<int>> bins(bands);
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const int first = triangles[t].y_min / band_rows, last = triangles[t].y_max / band_rows;
    for (int b = first; b <= std::min(last, bands - 1); ++b) bins[b].push_back(int(t));
  }
  return bins;
}

// Renders the scene into a view_width x view_height picture. The sample grid is cut into
// bands of rows rendered independently (each with small buffers that stay in cache), and
// each band ends in its finished output rows.
Image render_scene(const std::vector<RenderItem>& items, const RenderOptions& options,
                   const Camera& camera, int view_width, int view_height) {
  const int ss = options.supersample;
  const int width = view_width * ss, height = view_height * ss;
  const int threads = thread_count(options.threads);

  Scene scene;
  scene.basis = camera_basis(camera);
  scene.lighting = options.lighting;
  scene.specular_cutoff = std::pow(1.0 / 1024.0, 1.0 / options.lighting.shininess);
  const Eigen::Vector3d& kd = options.lighting.key_direction;
  scene.key_light =
      (kd.x() * scene.basis.right + kd.y() * scene.basis.up + kd.z() * scene.basis.toward_eye)
          .normalized();

  const Eigen::AlignedBox3d box = scene_bounds(items);
  detail::RasterFrame frame;
  frame.width = width;
  frame.height = height;
  frame.focal = 0.5 * height / std::tan(0.5 * camera.fov_y_deg * std::numbers::pi / 180.0);
  frame.near = std::max(1e-6, 1e-4 * ((camera.eye - box.center()).norm() + box.diagonal().norm()));

  std::vector<detail::ScreenTriangle> opaque, translucent;
  int global_face = 0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const RenderItem& item = items[i];
    const TriMesh& m = item.mesh;
    ItemShading s;
    s.item = &item;
    s.has_scalars = item.scalars.size() > 0;
    if (s.has_scalars) s.range = resolved_range(item);
    if (options.lighting.enabled) s.normals = detail::corner_normals(m, options.crease_angle_deg);
    scene.items.push_back(std::move(s));
    scene.face_offset.push_back(global_face);

    // Camera coordinates: x right, y up, z distance in front of the eye.
    Eigen::MatrixX3d cam(m.V.rows(), 3);
    for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
      const Eigen::Vector3d rel = m.V.row(v).transpose() - scene.basis.eye;
      cam(v, 0) = rel.dot(scene.basis.right);
      cam(v, 1) = rel.dot(scene.basis.up);
      cam(v, 2) = -rel.dot(scene.basis.toward_eye);
    }
    std::vector<detail::ScreenTriangle>& list = item.opacity < 1.0 ? translucent : opaque;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f, ++global_face) {
      scene.face_item.push_back(static_cast<int>(i));
      const std::array<Eigen::Vector3d, 3> p = {cam.row(m.F(f, 0)).transpose(),
                                                cam.row(m.F(f, 1)).transpose(),
                                                cam.row(m.F(f, 2)).transpose()};
      detail::setup_triangle(frame, p, global_face, list);
    }
  }

  // 16 output rows per band: ~0.5 MB of buffers per band at 800 px and 2x supersampling.
  const int band_rows = 16 * ss;
  const int bands = (height + band_rows - 1) / band_rows;
  const std::vector<std::vector<int>> opaque_bins = bin_by_band(opaque, band_rows, bands);
  const std::vector<std::vector<int>> translucent_bins = bin_by_band(translucent, band_rows, bands);

  const Rgba background = options.transparent_background
                              ? Rgba{}
                              : Rgba{float(options.background.x()), float(options.background.y()),
                                     float(options.background.z()), 1.0f};
  Image out{view_width, view_height,
            std::vector<std::uint8_t>(std::size_t(view_width) * view_height * 4)};

#pragma omp parallel num_threads(threads) if (threads > 1 && bands > 1)
  {
    BandBuffers buf;
#pragma omp for schedule(dynamic, 1)
    for (int band = 0; band < bands; ++band) {
      const int row0 = band * band_rows, row1 = std::min(height, row0 + band_rows);
      const std::size_t n = std::size_t(row1 - row0) * width;
      auto sample = [&](int x, int y) { return std::size_t(y - row0) * width + x; };

      // Opaque surfaces: nearest fragment per sample (ties go to the earlier triangle).
      buf.reset_fragments(n);
      for (int t : opaque_bins[band]) {
        const detail::ScreenTriangle& tri = opaque[t];
        detail::rasterize(tri, row0, row1, [&](int x, int y, float z, float b0, float b1, float) {
          const std::size_t i = sample(x, y);
          if (z < buf.depth[i]) {
            buf.depth[i] = z;
            buf.face[i] = tri.face;
            buf.b0[i] = b0;
            buf.b1[i] = b1;
          }
        });
      }
      buf.color.resize(n);
      for (std::size_t i = 0; i < n; ++i) {
        if (buf.face[i] < 0) {
          buf.color[i] = background;
        } else {
          const Eigen::Vector3d c = shade(scene, buf.face[i], buf.b0[i], buf.b1[i]);
          buf.color[i] = {float(clamp01(c.x())), float(clamp01(c.y())), float(clamp01(c.z())),
                          1.0f};
        }
      }

      // Translucent surfaces in front of the opaque ones, peeled nearest first and composited
      // front to back: C = sum_k T_k a_k c_k + T_L C_opaque, T_k = prod_{j<k} (1 - a_j).
      if (!translucent_bins[band].empty()) {
        buf.opaque_depth = buf.depth;
        buf.peeled.assign(n, 0.0f);  // depth of the last peeled layer
        buf.accumulated.assign(n, Rgba{});
        buf.transmittance.assign(n, 1.0f);
        for (int layer = 0; layer < options.translucent_layers; ++layer) {
          buf.depth = buf.opaque_depth;
          buf.face.assign(n, -1);
          for (int t : translucent_bins[band]) {
            const detail::ScreenTriangle& tri = translucent[t];
            detail::rasterize(tri, row0, row1,
                              [&](int x, int y, float z, float b0, float b1, float) {
                                const std::size_t i = sample(x, y);
                                if (z > buf.peeled[i] && z < buf.depth[i]) {
                                  buf.depth[i] = z;
                                  buf.face[i] = tri.face;
                                  buf.b0[i] = b0;
                                  buf.b1[i] = b1;
                                }
                              });
          }
          bool found = false;
          for (std::size_t i = 0; i < n; ++i) {
            if (buf.face[i] < 0) {
              buf.peeled[i] = std::numeric_limits<float>::infinity();
              continue;
            }
            found = true;
            const Eigen::Vector3d c = shade(scene, buf.face[i], buf.b0[i], buf.b1[i]);
            const float a = float(scene.items[scene.face_item[buf.face[i]]].item->opacity);
            const float w = buf.transmittance[i] * a;
            Rgba& acc = buf.accumulated[i];
            acc.r += w * float(clamp01(c.x()));
            acc.g += w * float(clamp01(c.y()));
            acc.b += w * float(clamp01(c.z()));
            acc.a += w;
            buf.transmittance[i] *= 1.0f - a;
            buf.peeled[i] = buf.depth[i];
          }
          if (!found) break;
        }
        for (std::size_t i = 0; i < n; ++i) {
          const float t = buf.transmittance[i];
          const Rgba& acc = buf.accumulated[i];
          Rgba& c = buf.color[i];
          c = {acc.r + t * c.r, acc.g + t * c.g, acc.b + t * c.b, acc.a + t * c.a};
        }
      }

      // Box filter over the ss x ss samples of each pixel, in premultiplied colour; the PNG
      // gets straight alpha.
      const float inv = 1.0f / float(ss * ss);
      for (int y = row0 / ss; y < row1 / ss; ++y) {
        for (int x = 0; x < view_width; ++x) {
          float r = 0, g = 0, b = 0, a = 0;
          for (int sy = 0; sy < ss; ++sy) {
            const Rgba* row = &buf.color[sample(x * ss, y * ss + sy)];
            for (int sx = 0; sx < ss; ++sx) {
              r += row[sx].r;
              g += row[sx].g;
              b += row[sx].b;
              a += row[sx].a;
            }
          }
          std::uint8_t* px = out.pixel(x, y);
          const float un = a > 0.0f ? 1.0f / a : 0.0f;
          px[0] = to_u8(r * un);
          px[1] = to_u8(g * un);
          px[2] = to_u8(b * un);
          px[3] = to_u8(a * inv);
        }
      }
    }
  }
  return out;
}

struct Layout {
  Viewport scene;
  int title_height = 0;
  int legend_width = 0;
  int scale = 1;
  std::optional<detail::LegendSpec> legend;
};

Layout layout_of(const std::vector<RenderItem>& items, const RenderOptions& options) {
  Layout l;
  l.scale = detail::text_scale_for(options.width, options.height);
  l.legend = legend_of(items, options);
  l.title_height = detail::title_strip_height(options.title, l.scale);
  l.legend_width = l.legend ? detail::legend_strip_width(*l.legend, l.scale) : 0;
  l.scene = {0, l.title_height, options.width - l.legend_width, options.height - l.title_height};
  constexpr int kMinScene = 16;
  SCULPTOR_CHECK(l.scene.width >= kMinScene && l.scene.height >= kMinScene, InvalidArgument,
                 "render: a {}x{} picture leaves {}x{} pixels for the scene after the title ({} "
                 "px) and legend ({} px), expected at least {}x{}; enlarge width/height or drop "
                 "the title or legend",
                 options.width, options.height, l.scene.width, l.scene.height, l.title_height,
                 l.legend_width, kMinScene, kMinScene);
  return l;
}

}  // namespace

void Lighting::validate() const {
  for (const auto& [name, value] :
       {std::pair{"ambient", ambient}, std::pair{"headlight", headlight}, std::pair{"key", key},
        std::pair{"specular", specular}}) {
    SCULPTOR_CHECK(std::isfinite(value) && value >= 0.0, InvalidArgument,
                   "Lighting.{} is {}, expected a finite value >= 0", name, value);
  }
  SCULPTOR_CHECK(std::isfinite(shininess) && shininess >= 1.0, InvalidArgument,
                 "Lighting.shininess is {}, expected a finite value >= 1", shininess);
  SCULPTOR_CHECK(key_direction.allFinite() && key_direction.norm() > 0.0, InvalidArgument,
                 "Lighting.key_direction is ({}, {}, {}), expected a finite non-zero vector",
                 key_direction.x(), key_direction.y(), key_direction.z());
  SCULPTOR_CHECK(back_face_brightness >= 0.0 && back_face_brightness <= 1.0, InvalidArgument,
                 "Lighting.back_face_brightness is {}, expected a value in [0, 1]",
                 back_face_brightness);
}

void RenderOptions::validate() const {
  SCULPTOR_CHECK(width >= 1 && height >= 1 && width <= kMaxImageSide && height <= kMaxImageSide,
                 InvalidArgument, "RenderOptions: size is {}x{}, expected 1..{} pixels per side",
                 width, height, kMaxImageSide);
  SCULPTOR_CHECK(supersample >= 1 && supersample <= 4, InvalidArgument,
                 "RenderOptions.supersample is {}, expected 1..4", supersample);
  SCULPTOR_CHECK(translucent_layers >= 1 && translucent_layers <= 16, InvalidArgument,
                 "RenderOptions.translucent_layers is {}, expected 1..16", translucent_layers);
  SCULPTOR_CHECK(in_unit_range(background), InvalidArgument,
                 "RenderOptions.background is ({}, {}, {}), expected RGB components in [0, 1]",
                 background.x(), background.y(), background.z());
  SCULPTOR_CHECK(
      text_color.allFinite() && (text_color.maxCoeff() < 0.0 || in_unit_range(text_color)),
      InvalidArgument,
      "RenderOptions.text_color is ({}, {}, {}), expected RGB in [0, 1] or all "
      "negative (automatic)",
      text_color.x(), text_color.y(), text_color.z());
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "RenderOptions.threads is {}, expected >= 0",
                 threads);
  SCULPTOR_CHECK(crease_angle_deg >= 0.0 && crease_angle_deg <= 180.0, InvalidArgument,
                 "RenderOptions.crease_angle_deg is {}, expected a value in [0, 180]",
                 crease_angle_deg);
  framing.validate();
  lighting.validate();
  if (camera) camera->validate();
}

Eigen::AlignedBox3d scene_bounds(const std::vector<RenderItem>& items) {
  Eigen::AlignedBox3d box;
  for (const RenderItem& item : items) {
    for (Eigen::Index v = 0; v < item.mesh.V.rows(); ++v) {
      box.extend(item.mesh.V.row(v).transpose());
    }
  }
  return box;
}

double scene_framing_distance(const std::vector<RenderItem>& items, const OrbitAngles& angles,
                              double aspect, const FramingOptions& options) {
  const Eigen::AlignedBox3d box = scene_bounds(items);
  SCULPTOR_CHECK(!box.isEmpty(), InvalidArgument,
                 "scene_framing_distance: the scene has no vertices");
  double distance = 0.0;
  for (const RenderItem& item : items) {
    if (item.mesh.V.rows() == 0) continue;
    distance =
        std::max(distance, framing_distance(item.mesh.V, box.center(), angles, aspect, options));
  }
  return distance;
}

Camera frame_scene(const std::vector<RenderItem>& items, const OrbitAngles& angles, double aspect,
                   const FramingOptions& options) {
  return orbit_camera_at(scene_bounds(items), angles,
                         scene_framing_distance(items, angles, aspect, options), options.fov_y_deg);
}

Viewport scene_viewport(const std::vector<RenderItem>& items, const RenderOptions& options) {
  options.validate();
  return layout_of(items, options).scene;
}

Image render(const std::vector<RenderItem>& items, const RenderOptions& options) {
  options.validate();
  validate_scene(items);
  const Layout layout = layout_of(items, options);
  const Camera camera =
      options.camera
          ? *options.camera
          : frame_scene(items, orbit_angles(options.view),
                        double(layout.scene.width) / double(layout.scene.height), options.framing);
  const Image scene = render_scene(items, options, camera, layout.scene.width, layout.scene.height);
  if (layout.title_height == 0 && layout.legend_width == 0) return scene;

  Image canvas = filled_image(options.width, options.height, options.background,
                              options.transparent_background ? 0.0 : 1.0);
  blit(canvas, scene, layout.scene.x, layout.scene.y);
  const Eigen::Vector3d ink = text_color_for(options);
  detail::draw_title(canvas, options.title, layout.title_height, ink, layout.scale);
  if (layout.legend) {
    detail::draw_legend(canvas, *layout.legend, layout.scene.width, layout.title_height,
                        layout.scene.height, ink, layout.scale);
  }
  return canvas;
}

std::vector<RenderItem> skull_face_overlay(const TriMesh& skull, const TriMesh& face,
                                           double face_opacity) {
  std::vector<RenderItem> items(2);
  items[0].mesh = skull;
  items[0].name = "skull";
  items[0].color = kBoneColor;
  items[1].mesh = face;
  items[1].name = "face";
  items[1].color = kSkinColor;
  items[1].opacity = face_opacity;
  return items;
}

}  // namespace sculptor
