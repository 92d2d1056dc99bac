#pragma once
// Several pictures on one sheet: subjects side by side, or a turntable around a scene.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/render/image.hpp"
#include "sculptor/render/render.hpp"

namespace sculptor {

struct ContactSheetOptions {
  int columns = 0;                    // 0 = ceil(sqrt(number of images))
  std::vector<std::string> labels{};  // one per image (drawn under it) or empty
  std::string title{};                // drawn above the grid when not empty
  int spacing = 8;                    // pixels between cells and around the grid
  Eigen::Vector3d background = Eigen::Vector3d::Ones();
  Eigen::Vector3d text_color = Eigen::Vector3d::Zero();
  int text_scale = 0;  // 0 = from the cell size: 1 below 300 pixels, 2 up to 500, then 3
  void validate() const;
};

// Images in row-major order on a grid whose cells are as large as the largest image; smaller
// images are centred in their cell. Throws InvalidArgument for no images, a malformed image,
// or a label count that is neither 0 nor the image count.
Image contact_sheet(const std::vector<Image>& images, const ContactSheetOptions& options = {});

struct TurntableOptions {
  int frames = 8;              // views evenly spaced around the vertical (+Y) axis
  int columns = 4;             // of the sheet; 0 = ceil(sqrt(frames))
  double elevation_deg = 0.0;  // camera height angle, the same in every frame
  bool labels = true;          // "azimuth -45" under each frame
  void validate() const;
};

// Frame k looks from azimuth -360 k / frames degrees (frame 0 is the front view; the camera
// then moves toward the subject's right). All frames share one camera distance, so the
// subject keeps its size; each frame is options.width x options.height and shows the legend,
// the sheet carries options.title. options.view and options.camera are ignored.
Image turntable(const std::vector<RenderItem>& items, const RenderOptions& options = {},
                const TurntableOptions& turntable_options = {});

}  // namespace sculptor
