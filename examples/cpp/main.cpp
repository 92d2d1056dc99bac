// The built-in model: a head at +2 sd of shape 1 with the jaw open 10 degrees, written as PLY,
// then fitted back from its face alone (closest points, no landmarks).
#include <sculptor/io/mesh_io.hpp>
#include <sculptor/sculptor.hpp>

#include <cstdio>
#include <numbers>

int main() {
  const sculptor::SculptorModel model = sculptor::load();  // or load("model.npz" / "paradict.npy")
  sculptor::ModelParams p = sculptor::zero_params(model);
  p.shape(0) = 2.0f;
  p.jaw_rot.x() = static_cast<float>(10.0 * std::numbers::pi / 180.0);
  const std::vector<sculptor::TriMesh> head = sculptor::meshes(model, p);  // mandible, maxilla, face
  for (std::size_t i = 0; i < head.size(); ++i)
    sculptor::io::write_mesh(model.parts[i].name + ".ply", head[i]);

  sculptor::Scan scan;  // or sculptor::read_scan("folder with face.ply, ...")
  scan.source = "the generated face";
  sculptor::TriMesh face = head[2];
  face.V.rowwise() += Eigen::RowVector3d(0, 40, 25);  // moved off the model frame
  scan.parts.emplace_back("face", face);
  sculptor::HeadFitOptions options;
  options.method = sculptor::FitMethod::ClosestPoint;  // as for any scan (Auto: vertex to vertex here)
  options.pose = true;                                 // the jaw is open
  const sculptor::HeadFit fit = sculptor::fit(model, scan, options);
  std::printf("fitted shape 1: %.2f (true 2.00), jaw %.1f deg (true 10.0), %s, %s, %.2f s\n", fit.params.shape(0),
              fit.params.jaw_rot.norm() * 180.0 / std::numbers::pi, fit.placement.c_str(),
              fit.converged ? "converged" : "round limit", fit.seconds);
  return 0;
}
