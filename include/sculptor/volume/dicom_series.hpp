#pragma once
// What a DICOM folder holds, series by series (read_volume.hpp lists and reads them). No Eigen
// here: src/volume/itk_read.cpp includes this next to ITK, whose bundled Eigen 3.3 cannot share a
// translation unit with the system Eigen 3.4.
#include <string>

namespace sculptor::volume {

struct SeriesSummary {
  std::string uid;          // SeriesInstanceUID (0020,000E)
  int number = 0;           // SeriesNumber (0020,0011); 0 when absent
  std::string description;  // SeriesDescription (0008,103E)
  std::string modality;     // Modality (0008,0060): "CT", "MR", ...
  int files = 0;            // image files (slices) in the series
  int rows = 0, cols = 0;   // slice size
  std::string
      orientation;  // "axial", "coronal", "sagittal" (slice normal within 37 degrees) or "oblique"
  // Angle between the slice normal and the line through the first and last slice positions:
  // a CT gantry tilt (0 for an untilted stack; GantryDetectorTilt (0018,1120) for one slice).
  double tilt_deg = 0;
  bool is_default = false;  // what read_volume takes without ReadVolumeOptions::series
};

}  // namespace sculptor::volume
