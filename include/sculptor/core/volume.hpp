#pragma once
// A voxel volume in the model frame (DESIGN.md §2: mm, +X subject's left, +Y up, +Z forward).
//
// Voxel (i, j, k) sits at world = origin_mm + direction * (spacing_mm .* (i, j, k)), with i the
// fastest index in `voxels`. A CT scan in the usual axial layout (i toward the patient's left,
// j toward posterior, k toward superior, i.e. DICOM LPS) has direction columns (1,0,0), (0,0,-1),
// (0,1,0): see axial_direction(). File formats convert to their own patient frame at the
// boundary (io/volume_io.hpp).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace sculptor {

template <class T>
struct Volume {
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();  // voxels along i, j, k
  Eigen::Vector3d spacing_mm = Eigen::Vector3d::Ones();
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();      // centre of voxel (0,0,0)
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();  // columns: i, j, k axes
  std::vector<T> voxels;                                    // dims.prod() values

  std::size_t num_voxels() const {
    return static_cast<std::size_t>(dims.x()) * static_cast<std::size_t>(dims.y()) *
           static_cast<std::size_t>(dims.z());
  }
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * static_cast<std::size_t>(dims.y()) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(dims.x()) +
           static_cast<std::size_t>(i);
  }
  T& at(int i, int j, int k) { return voxels[index(i, j, k)]; }
  const T& at(int i, int j, int k) const { return voxels[index(i, j, k)]; }
  Eigen::Vector3d world(double i, double j, double k) const {
    return origin_mm + direction * spacing_mm.cwiseProduct(Eigen::Vector3d(i, j, k));
  }
  // Continuous voxel coordinates of a world point (inverse of world()).
  Eigen::Vector3d voxel_coords(const Eigen::Vector3d& world_mm) const {
    return (direction.transpose() * (world_mm - origin_mm)).cwiseQuotient(spacing_mm);
  }
};

using VolumeI16 = Volume<std::int16_t>;
using VolumeU8 = Volume<std::uint8_t>;
using VolumeF = Volume<float>;

// Direction of an axial CT (i -> patient left, j -> posterior, k -> superior) in the model frame.
inline Eigen::Matrix3d axial_direction() {
  Eigen::Matrix3d d;
  d << 1, 0, 0,  //
      0, 0, 1,   //
      0, -1, 0;
  return d;
}

}  // namespace sculptor
