#include "sculptor/render/contact_sheet.hpp"

#include <algorithm>
#include <cmath>

#include "legend.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/render/text.hpp"

namespace sculptor {

void ContactSheetOptions::validate() const {
  SCULPTOR_CHECK(columns >= 0, InvalidArgument, "ContactSheetOptions.columns is {}, expected >= 0",
                 columns);
  SCULPTOR_CHECK(spacing >= 0 && spacing <= 1024, InvalidArgument,
                 "ContactSheetOptions.spacing is {}, expected 0..1024 pixels", spacing);
  SCULPTOR_CHECK(text_scale >= 0 && text_scale <= 16, InvalidArgument,
                 "ContactSheetOptions.text_scale is {}, expected 0..16", text_scale);
  for (const Eigen::Vector3d* c : {&background, &text_color}) {
    SCULPTOR_CHECK(c->allFinite() && c->minCoeff() >= 0.0 && c->maxCoeff() <= 1.0, InvalidArgument,
                   "ContactSheetOptions: colour ({}, {}, {}), expected RGB components in [0, 1]",
                   c->x(), c->y(), c->z());
  }
}

Image contact_sheet(const std::vector<Image>& images, const ContactSheetOptions& options) {
  options.validate();
  SCULPTOR_CHECK(!images.empty(), InvalidArgument,
                 "contact_sheet: no images, expected at least one");
  SCULPTOR_CHECK(options.labels.empty() || options.labels.size() == images.size(), InvalidArgument,
                 "contact_sheet: {} labels for {} images, expected 0 or {}", options.labels.size(),
                 images.size(), images.size());
  int cell_w = 0, cell_h = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const Image& im = images[i];
    SCULPTOR_CHECK(
        im.width > 0 && im.height > 0 && im.rgba.size() == std::size_t(im.width) * im.height * 4,
        InvalidArgument,
        "contact_sheet: image {} is {}x{} with {} bytes, expected a positive size and "
        "width*height*4 bytes",
        i, im.width, im.height, im.rgba.size());
    cell_w = std::max(cell_w, im.width);
    cell_h = std::max(cell_h, im.height);
  }
  const int n = static_cast<int>(images.size());
  const int columns = options.columns > 0
                          ? std::min(options.columns, n)
                          : static_cast<int>(std::ceil(std::sqrt(double(n)) - 1e-9));
  const int rows = (n + columns - 1) / columns;
  // Labels under small cells still need to be legible: 2x from 300-pixel cells on.
  const int scale =
      options.text_scale > 0
          ? options.text_scale
          : std::clamp(static_cast<int>(std::lround(std::min(cell_w, cell_h) / 200.0)), 1, 3);
  int label_h = 0;
  for (const std::string& label : options.labels) {
    label_h = std::max(label_h, text_size(label, scale).height + 4 * scale);
  }
  const int title_h =
      options.title.empty() ? 0 : text_size(options.title, scale + 1).height + options.spacing;
  const int sp = options.spacing;
  const std::int64_t sheet_w = std::int64_t(columns) * (cell_w + sp) + sp;
  const std::int64_t sheet_h = std::int64_t(rows) * (cell_h + label_h + sp) + sp + title_h;
  SCULPTOR_CHECK(sheet_w <= 65536 && sheet_h <= 65536, InvalidArgument,
                 "contact_sheet: the sheet would be {}x{} pixels, expected at most 65536 per side",
                 sheet_w, sheet_h);
  Image sheet =
      filled_image(static_cast<int>(sheet_w), static_cast<int>(sheet_h), options.background);
  if (!options.title.empty()) {
    const TextSize size = text_size(options.title, scale + 1);
    draw_text(sheet, (sheet.width - size.width) / 2, sp, options.title, options.text_color,
              scale + 1);
  }
  for (int i = 0; i < n; ++i) {
    const int col = i % columns, row = i / columns;
    const int x = sp + col * (cell_w + sp);
    const int y = title_h + sp + row * (cell_h + label_h + sp);
    const Image& im = images[i];
    // Composite over the sheet colour: pictures with a transparent background stay readable.
    for (int yy = 0; yy < im.height; ++yy) {
      for (int xx = 0; xx < im.width; ++xx) {
        const std::uint8_t* s = im.pixel(xx, yy);
        std::uint8_t* d =
            sheet.pixel(x + (cell_w - im.width) / 2 + xx, y + (cell_h - im.height) / 2 + yy);
        const int a = s[3];
        for (int c = 0; c < 3; ++c) d[c] = std::uint8_t((s[c] * a + d[c] * (255 - a) + 127) / 255);
      }
    }
    if (!options.labels.empty() && !options.labels[i].empty()) {
      const TextSize size = text_size(options.labels[i], scale);
      draw_text(sheet, x + (cell_w - size.width) / 2, y + cell_h + 2 * scale, options.labels[i],
                options.text_color, scale);
    }
  }
  return sheet;
}

void TurntableOptions::validate() const {
  SCULPTOR_CHECK(frames >= 1 && frames <= 360, InvalidArgument,
                 "TurntableOptions.frames is {}, expected 1..360", frames);
  SCULPTOR_CHECK(columns >= 0, InvalidArgument, "TurntableOptions.columns is {}, expected >= 0",
                 columns);
  SCULPTOR_CHECK(std::isfinite(elevation_deg) && std::abs(elevation_deg) < 90.0, InvalidArgument,
                 "TurntableOptions.elevation_deg is {}, expected a value in (-90, 90)",
                 elevation_deg);
}

Image turntable(const std::vector<RenderItem>& items, const RenderOptions& options,
                const TurntableOptions& turntable_options) {
  turntable_options.validate();
  RenderOptions frame_options = options;
  frame_options.title.clear();
  frame_options.camera.reset();
  const Viewport viewport = scene_viewport(items, frame_options);
  const double aspect = double(viewport.width) / double(viewport.height);
  validate_scene(items);
  const Eigen::AlignedBox3d box = scene_bounds(items);
  std::vector<OrbitAngles> angles(turntable_options.frames);
  double distance = 0.0;
  for (int k = 0; k < turntable_options.frames; ++k) {
    const double azimuth = k == 0 ? 0.0 : -360.0 * k / turntable_options.frames;  // not "-0"
    angles[k] = {azimuth, turntable_options.elevation_deg};
    distance =
        std::max(distance, scene_framing_distance(items, angles[k], aspect, options.framing));
  }
  std::vector<Image> frames;
  ContactSheetOptions sheet;
  sheet.columns = turntable_options.columns;
  sheet.title = options.title;
  sheet.background = options.background;
  const double luminance = 0.2126 * options.background.x() + 0.7152 * options.background.y() +
                           0.0722 * options.background.z();
  sheet.text_color = options.text_color.minCoeff() >= 0.0 ? options.text_color
                     : luminance < 0.5                    ? Eigen::Vector3d::Ones()
                                                          : Eigen::Vector3d::Zero();
  for (const OrbitAngles& a : angles) {
    frame_options.camera = orbit_camera_at(box, a, distance, options.framing.fov_y_deg);
    frames.push_back(render(items, frame_options));
    if (turntable_options.labels)
      sheet.labels.push_back(fmt::format("azimuth {:g}", a.azimuth_deg));
  }
  return contact_sheet(frames, sheet);
}

}  // namespace sculptor
