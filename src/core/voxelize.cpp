// Scanline voxelisation: rays along j at samples x samples positions per (i, k) voxel column,
// crossings with every triangle over the ray, even-odd intervals, exact overlap of each interval
// with the voxels along the ray. Written here because the Debian libraries at hand (VTK's
// vtkPolyDataToImageStencil, ITK's TriangleMeshToBinaryImageFilter) produce binary masks only,
// and the synthetic CT needs partial-volume fractions.
#include "sculptor/core/voxelize.hpp"

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor {

void VoxelizeOptions::validate() const {
  SCULPTOR_CHECK(samples >= 1 && samples <= 16, InvalidArgument,
                 "VoxelizeOptions.samples is {}, expected 1..16", samples);
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "VoxelizeOptions.threads is {}, expected >= 0",
                 threads);
}

VolumeF voxel_coverage(const TriMesh& mesh, const VolumeF& grid, const VoxelizeOptions& options) {
  options.validate();
  SCULPTOR_CHECK(grid.dims.minCoeff() > 0, InvalidArgument, "voxel_coverage: grid dims {}x{}x{}",
                 grid.dims.x(), grid.dims.y(), grid.dims.z());
  SCULPTOR_CHECK(mesh.V.allFinite(), InvalidArgument,
                 "voxel_coverage: mesh has non-finite vertices");
  if (mesh.F.rows() > 0) {
    SCULPTOR_CHECK(mesh.F.minCoeff() >= 0 && mesh.F.maxCoeff() < mesh.V.rows(), InvalidArgument,
                   "voxel_coverage: face indices outside 0..{}", mesh.V.rows() - 1);
  }
  VolumeF out = grid;
  out.voxels.assign(grid.num_voxels(), 0.0f);
  const int nx = grid.dims.x(), ny = grid.dims.y(), nz = grid.dims.z(), s = options.samples;

  // Vertices in continuous voxel coordinates.
  Eigen::MatrixX3d U(mesh.V.rows(), 3);
  for (Eigen::Index v = 0; v < mesh.V.rows(); ++v)
    U.row(v) = grid.voxel_coords(mesh.V.row(v).transpose()).transpose();

  // Triangles bucketed by the k-slices their (i, k) shadow touches.
  std::vector<std::vector<int>> by_slice(static_cast<std::size_t>(nz));
  for (int f = 0; f < mesh.F.rows(); ++f) {
    double kmin = 1e300, kmax = -1e300;
    for (int c = 0; c < 3; ++c) {
      kmin = std::min(kmin, U(mesh.F(f, c), 2));
      kmax = std::max(kmax, U(mesh.F(f, c), 2));
    }
    const int k0 = std::max(0, static_cast<int>(std::floor(kmin + 0.5)));
    const int k1 = std::min(nz - 1, static_cast<int>(std::floor(kmax + 0.5)));
    for (int k = k0; k <= k1; ++k) by_slice[static_cast<std::size_t>(k)].push_back(f);
  }
  // Sample offsets inside a voxel; a tiny irrational shift keeps rays off vertices and edges
  // of meshes built on round coordinates.
  std::vector<double> offsets(static_cast<std::size_t>(s));
  for (int a = 0; a < s; ++a)
    offsets[static_cast<std::size_t>(a)] = (a + 0.5) / s - 0.5 + 1.3e-7 * std::sqrt(2.0);
  const float weight = 1.0f / static_cast<float>(s * s);
  const int threads = thread_count(options.threads);

#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int k = 0; k < nz; ++k) {
    const std::vector<int>& tris = by_slice[static_cast<std::size_t>(k)];
    if (tris.empty()) continue;
    // Crossings of every ray of this slice: ray (ii, b) at i = ii / s, k + offsets[b].
    std::vector<std::vector<double>> hits(static_cast<std::size_t>(nx * s) * s);
    for (int f : tris) {
      const Eigen::Vector3d a = U.row(mesh.F(f, 0)), b = U.row(mesh.F(f, 1)),
                            c = U.row(mesh.F(f, 2));
      // Barycentric coordinates in the (i, k) plane.
      const double det = (b.x() - a.x()) * (c.z() - a.z()) - (c.x() - a.x()) * (b.z() - a.z());
      if (std::abs(det) < 1e-300) continue;  // edge-on to the rays: crosses none of them
      const double imin = std::min({a.x(), b.x(), c.x()}), imax = std::max({a.x(), b.x(), c.x()});
      const int ii0 = std::max(0, static_cast<int>(std::ceil((imin + 0.5) * s - 0.5)) - 1);
      const int ii1 =
          std::min(nx * s - 1, static_cast<int>(std::floor((imax + 0.5) * s - 0.5)) + 1);
      for (int bb = 0; bb < s; ++bb) {
        const double kr = k + offsets[static_cast<std::size_t>(bb)];
        for (int ii = ii0; ii <= ii1; ++ii) {
          const double ir = ii / s + offsets[static_cast<std::size_t>(ii % s)];
          const double l1 = ((ir - a.x()) * (c.z() - a.z()) - (c.x() - a.x()) * (kr - a.z())) / det;
          const double l2 = ((b.x() - a.x()) * (kr - a.z()) - (ir - a.x()) * (b.z() - a.z())) / det;
          const double l0 = 1.0 - l1 - l2;
          if (l0 < 0 || l1 < 0 || l2 < 0) continue;
          hits[static_cast<std::size_t>(ii) * s + bb].push_back(l0 * a.y() + l1 * b.y() +
                                                                l2 * c.y());
        }
      }
    }
    for (int ii = 0; ii < nx * s; ++ii) {
      const int i = ii / s;
      for (int bb = 0; bb < s; ++bb) {
        std::vector<double>& h = hits[static_cast<std::size_t>(ii) * s + bb];
        if (h.size() < 2) continue;
        std::sort(h.begin(), h.end());
        // Even-odd: [h0, h1], [h2, h3], ... are inside. Voxel j spans [j - 0.5, j + 0.5].
        for (std::size_t p = 0; p + 1 < h.size(); p += 2) {
          const double j0 = std::max(h[p], -0.5), j1 = std::min(h[p + 1], ny - 0.5);
          if (j1 <= j0) continue;
          const int ja = static_cast<int>(std::floor(j0 + 0.5)),
                    jb = static_cast<int>(std::floor(j1 + 0.5));
          for (int j = ja; j <= std::min(jb, ny - 1); ++j) {
            const double overlap = std::min(j1, j + 0.5) - std::max(j0, j - 0.5);
            if (overlap > 0) out.at(i, j, k) += weight * static_cast<float>(overlap);
          }
        }
      }
    }
  }
  for (float& x : out.voxels) x = std::min(x, 1.0f);
  return out;
}

}  // namespace sculptor
