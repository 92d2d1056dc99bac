#include "sculptor/remesh/remesh.hpp"

#include <vtkCellArray.h>
#include <vtkCleanPolyData.h>
#include <vtkIdList.h>
#include <vtkLinearSubdivisionFilter.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkQuadricDecimation.h>
#include <vtkSmartPointer.h>
#include <vtkTriangleFilter.h>

#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::remesh {

void RemeshOptions::validate() const {
  SCULPTOR_CHECK(target_vertices >= 4, InvalidArgument, "remesh: target_vertices must be >= 4");
  SCULPTOR_CHECK(noise_mm >= 0 && std::isfinite(noise_mm), InvalidArgument,
                 "remesh: noise_mm must be >= 0");
}

namespace {
vtkSmartPointer<vtkPolyData> to_vtk(const TriMesh& m) {
  vtkNew<vtkPoints> pts;
  pts->SetDataTypeToDouble();
  pts->SetNumberOfPoints(m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) pts->SetPoint(i, m.V(i, 0), m.V(i, 1), m.V(i, 2));
  vtkNew<vtkCellArray> cells;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const vtkIdType ids[3] = {m.F(f, 0), m.F(f, 1), m.F(f, 2)};
    cells->InsertNextCell(3, ids);
  }
  auto pd = vtkSmartPointer<vtkPolyData>::New();
  pd->SetPoints(pts);
  pd->SetPolys(cells);
  return pd;
}

TriMesh from_vtk(vtkPolyData* pd) {
  TriMesh m;
  m.V.resize(pd->GetNumberOfPoints(), 3);
  for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); ++i) {
    double p[3];
    pd->GetPoint(i, p);
    m.V.row(i) << p[0], p[1], p[2];
  }
  std::vector<Eigen::Vector3i> tris;
  vtkCellArray* polys = pd->GetPolys();
  vtkNew<vtkIdList> ids;
  polys->InitTraversal();
  while (polys->GetNextCell(ids)) {
    if (ids->GetNumberOfIds() != 3) continue;
    const Eigen::Vector3i t(static_cast<int>(ids->GetId(0)), static_cast<int>(ids->GetId(1)),
                            static_cast<int>(ids->GetId(2)));
    if (t(0) == t(1) || t(1) == t(2) || t(0) == t(2)) continue;
    tris.push_back(t);
  }
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t f = 0; f < tris.size(); ++f) m.F.row(static_cast<Eigen::Index>(f)) = tris[f].transpose();
  return m;
}
}  // namespace

TriMesh remesh(const TriMesh& mesh, const RemeshOptions& options) {
  options.validate();
  SCULPTOR_CHECK(mesh.V.rows() >= 3 && mesh.F.rows() >= 1, InvalidArgument, "remesh: empty mesh");
  vtkSmartPointer<vtkPolyData> pd = to_vtk(mesh);
  int levels = 0;
  for (double n = static_cast<double>(mesh.V.rows()); n < 4.0 * options.target_vertices; n *= 4) ++levels;
  if (levels > 0) {
    vtkNew<vtkLinearSubdivisionFilter> sub;
    sub->SetInputData(pd);
    sub->SetNumberOfSubdivisions(levels);
    sub->Update();
    pd = sub->GetOutput();
  }
  const double n = static_cast<double>(pd->GetNumberOfPoints());
  if (n > options.target_vertices) {
    vtkNew<vtkQuadricDecimation> dec;
    dec->SetInputData(pd);
    dec->SetTargetReduction(1.0 - options.target_vertices / n);
    dec->VolumePreservationOn();
    dec->Update();
    vtkNew<vtkCleanPolyData> clean;
    clean->SetInputConnection(dec->GetOutputPort());
    clean->Update();
    pd = clean->GetOutput();
  }
  TriMesh out = from_vtk(pd);
  if (options.noise_mm > 0) {
    const Eigen::MatrixX3d N = per_vertex_normals(out.V, out.F);
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<double> gauss(0.0, options.noise_mm);
    for (Eigen::Index i = 0; i < out.V.rows(); ++i) out.V.row(i) += gauss(rng) * N.row(i);
  }
  return out;
}

}  // namespace sculptor::remesh
