// Surfaces with VTK 9.1; VTK headers stay in this file (compile time).
#include "sculptor/volume/surface.hpp"

#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkCellData.h>
#include <vtkFlyingEdges3D.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkIdList.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataConnectivityFilter.h>
#include <vtkQuadricDecimation.h>
#include <vtkSmartPointer.h>
#include <vtkWindowedSincPolyDataFilter.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <numeric>

#include "sculptor/core/error.hpp"

namespace sculptor::volume {
namespace {

template <class T>
using Ptr = vtkSmartPointer<T>;

}  // namespace

TriMesh extract_surface(const VolumeF& field, const SurfaceOptions& o) {
  SCULPTOR_CHECK(field.dims.minCoeff() > 0 && field.voxels.size() == field.num_voxels(),
                 InvalidArgument, "extract_surface: empty or inconsistent field");
  // The image lives in its own axis-aligned frame (spacing in mm, origin 0) so that smoothing
  // and decimation work in mm; points are mapped to the world afterwards.
  auto image = Ptr<vtkImageData>::New();
  image->SetDimensions(field.dims.x(), field.dims.y(), field.dims.z());
  image->SetSpacing(field.spacing_mm.x(), field.spacing_mm.y(), field.spacing_mm.z());
  image->SetOrigin(0, 0, 0);
  auto scalars = Ptr<vtkFloatArray>::New();
  scalars->SetNumberOfComponents(1);
  // VTK reads the buffer in place (save = 1: VTK never frees it).
  scalars->SetArray(const_cast<float*>(field.voxels.data()),
                    static_cast<vtkIdType>(field.voxels.size()), 1);
  image->GetPointData()->SetScalars(scalars);

  auto fe = Ptr<vtkFlyingEdges3D>::New();
  fe->SetInputData(image);
  fe->SetValue(0, o.iso);
  fe->ComputeNormalsOff();
  fe->ComputeGradientsOff();
  fe->ComputeScalarsOff();
  fe->Update();
  Ptr<vtkPolyData> poly = fe->GetOutput();
  if (poly->GetNumberOfPolys() == 0) return {};

  if (o.largest_component_only || o.min_component_area_mm2 > 0) {
    auto conn = Ptr<vtkPolyDataConnectivityFilter>::New();
    conn->SetInputData(poly);
    if (o.largest_component_only) {
      conn->SetExtractionModeToLargestRegion();
      conn->Update();
      poly = conn->GetOutput();
    } else {
      conn->SetExtractionModeToAllRegions();
      conn->ColorRegionsOn();
      conn->Update();
      const int regions = conn->GetNumberOfExtractedRegions();
      // Area per region, from the RegionId cell data.
      vtkPolyData* all = conn->GetOutput();
      // RegionId is point data in VTK 9.1 (cell data only in later versions).
      vtkDataArray* rid = all->GetPointData()->GetArray("RegionId");
      SCULPTOR_CHECK(rid != nullptr, Error, "extract_surface: VTK gave no RegionId array");
      std::vector<double> area(static_cast<std::size_t>(regions), 0.0);
      auto it = vtk::TakeSmartPointer(all->GetPolys()->NewIterator());
      for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
        vtkIdType n;
        const vtkIdType* ids;
        it->GetCurrentCell(n, ids);
        if (n != 3) continue;
        double x[3][3];
        for (int c = 0; c < 3; ++c) all->GetPoint(ids[c], x[c]);
        const Eigen::Vector3d e1(x[1][0] - x[0][0], x[1][1] - x[0][1], x[1][2] - x[0][2]);
        const Eigen::Vector3d e2(x[2][0] - x[0][0], x[2][1] - x[0][1], x[2][2] - x[0][2]);
        const auto r = static_cast<std::size_t>(rid->GetTuple1(ids[0]));
        if (r < area.size()) area[r] += 0.5 * e1.cross(e2).norm();
      }
      auto keep = Ptr<vtkPolyDataConnectivityFilter>::New();
      keep->SetInputData(poly);
      keep->SetExtractionModeToSpecifiedRegions();
      for (int r = 0; r < regions; ++r)
        if (area[static_cast<std::size_t>(r)] >= o.min_component_area_mm2) keep->AddSpecifiedRegion(r);
      keep->Update();
      poly = keep->GetOutput();
    }
  }
  if (o.smoothing_iterations > 0 && poly->GetNumberOfPolys() > 0) {
    auto smooth = Ptr<vtkWindowedSincPolyDataFilter>::New();
    smooth->SetInputData(poly);
    smooth->SetNumberOfIterations(o.smoothing_iterations);
    smooth->SetPassBand(o.smoothing_passband);
    smooth->BoundarySmoothingOff();
    smooth->FeatureEdgeSmoothingOff();
    smooth->NonManifoldSmoothingOn();
    smooth->NormalizeCoordinatesOn();
    smooth->Update();
    poly = smooth->GetOutput();
  }
  if (o.target_vertices > 0 && poly->GetNumberOfPoints() > o.target_vertices) {
    auto dec = Ptr<vtkQuadricDecimation>::New();
    dec->SetInputData(poly);
    dec->SetTargetReduction(1.0 - static_cast<double>(o.target_vertices) /
                                      static_cast<double>(poly->GetNumberOfPoints()));
    dec->VolumePreservationOn();
    dec->Update();
    poly = dec->GetOutput();
  }
  // To TriMesh, dropping unused points.
  const vtkIdType np = poly->GetNumberOfPoints();
  std::vector<int> remap(static_cast<std::size_t>(np), -1);
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(static_cast<std::size_t>(poly->GetNumberOfPolys()));
  auto it = vtk::TakeSmartPointer(poly->GetPolys()->NewIterator());
  int used = 0;
  for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
    vtkIdType n;
    const vtkIdType* ids;
    it->GetCurrentCell(n, ids);
    if (n != 3) continue;
    Eigen::Vector3i t;
    for (int c = 0; c < 3; ++c) {
      int& r = remap[static_cast<std::size_t>(ids[c])];
      if (r < 0) r = used++;
      t(c) = r;
    }
    if (t(0) != t(1) && t(1) != t(2) && t(0) != t(2)) tris.push_back(t);
  }
  TriMesh mesh;
  mesh.V.resize(used, 3);
  const Eigen::Matrix3d d = field.direction;
  for (vtkIdType p = 0; p < np; ++p) {
    const int r = remap[static_cast<std::size_t>(p)];
    if (r < 0) continue;
    double x[3];
    poly->GetPoint(p, x);
    mesh.V.row(r) = (field.origin_mm + d * Eigen::Vector3d(x[0], x[1], x[2])).transpose();
  }
  mesh.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f) mesh.F.row(static_cast<Eigen::Index>(f)) = tris[f];
  // Outward = toward lower values. The field is below iso on its border, so the surface is
  // closed and a positive enclosed volume means outward normals (a mirrored direction matrix
  // would otherwise flip VTK's orientation).
  double vol = 0;
  for (int f = 0; f < mesh.num_faces(); ++f)
    vol += mesh.V.row(mesh.F(f, 0)).dot(mesh.V.row(mesh.F(f, 1)).cross(mesh.V.row(mesh.F(f, 2))));
  if (vol < 0) mesh.F.col(1).swap(mesh.F.col(2));
  return mesh;
}

}  // namespace sculptor::volume
