#pragma once
// Repair of scanner / CT-export / 3D Slicer meshes before registration: weld duplicate
// vertices, drop degenerate and duplicate triangles, split non-manifold edges, remove debris,
// fill small holes and orient every piece consistently (closed pieces outward).
//
// The steps run in that order. Per-vertex attributes (colors, vertex_scalars, and UV / N
// when they are per-vertex, i.e. F_uv / F_n empty) follow their vertices; per-corner indices
// (F_uv, F_n) stay row-aligned with F; groups (face runs) shrink with the faces removed, and
// the triangles that fill holes are appended after the last face in a group "filled_holes".
// Vertices that no triangle uses any more are dropped; vertices no triangle used in the input
// are kept as they were.
#include <string>

#include "sculptor/core/mesh.hpp"

namespace sculptor {

// Defaults are for skull parts in millimetres (the paper starts from clean meshes and names
// none): a hole below 5 mm is a scan or segmentation gap, a cut part's rim is tens of mm.
struct MeshRepairOptions {
  // Vertices closer than merge_tolerance * (bounding-box diagonal) are welded into the first
  // of them; a triangle with less area than the square of that distance is degenerate.
  // 0 = no welding (only exactly zero-area triangles are degenerate).
  double merge_tolerance = 1e-6;
  // Triangles with a repeated index or (near-)zero area, and triangles on the same three
  // vertices as an earlier one (either winding), are removed.
  bool remove_degenerate = true;
  // Edges shared by more than two triangles: first the dangling flaps on them (triangles with
  // no two-triangle edge: a fin, a triangle folded onto its neighbours, as in ArtiSynth's
  // jaw.obj) are dropped, later ones first, until two triangles are left. Edges still over two
  // are split by duplicating their end vertices: at each such vertex the triangles are grouped
  // into fans joined across two-triangle edges, and every fan but the first gets its own copy
  // of the vertex (a flap of several triangles becomes a piece of its own, which the debris
  // step may remove; two surfaces touching along an edge come apart). Where a fan still holds
  // more than two triangles on one edge, the later triangles are dropped.
  bool fix_nonmanifold = true;
  // Connected pieces (sharing vertices) with less than this share of the total area are
  // removed; the largest piece always stays. 0 = keep all. 0.1 %, not 1 %: ArtiSynth's
  // maxilla.obj is 30 pieces, its teeth 0.7-1.7 % of the area each.
  double debris_area_fraction = 0.001;
  // Boundary loops whose diameter (largest distance between two of their vertices) is below
  // this are triangulated (ear clipping, no new vertices). 0 = fill none. A loop stays open
  // when no valid triangulation is found or when it bounds most of its piece (a loose flap).
  double max_hole_diameter_mm = 5.0;
  // Consistent winding per piece (the winding most of its triangles already have); closed
  // pieces turned outward (positive signed volume).
  bool orient = true;

  void validate() const;  // throws InvalidArgument naming the field and the accepted range
};

struct MeshRepairReport {
  int vertices_merged = 0;            // vertices welded into another one
  int degenerate_removed = 0;         // repeated-index or zero-area triangles
  int duplicate_faces_removed = 0;    // same three vertices as an earlier triangle
  int nonmanifold_edges = 0;          // edges with > 2 triangles, after welding and de-duplication
  int nonmanifold_fixed = 0;          // of those, edges with <= 2 triangles after the split
  int nonmanifold_faces_dropped = 0;  // dangling flaps, and extras the split left
  int pieces_removed = 0;             // debris pieces
  int faces_removed_as_debris = 0;
  int holes_filled = 0;
  int faces_reoriented = 0;     // input triangles whose winding was turned
  int boundary_loops_left = 0;  // open boundary loops in the result (a cut part's rim)

  // true when the mesh was (or, from inspect_mesh, would be) modified.
  bool changed() const;
  // One line: "welded 12 vertices, fixed 2 non-manifold edges, ..." or "nothing to repair",
  // followed by the boundary loops left open, if any.
  std::string summary() const;
};

// Repairs `mesh` in place; a mesh with nothing to repair is left bit-identical.
// Throws InvalidArgument when F indexes outside V or a per-vertex attribute has the wrong
// number of rows.
MeshRepairReport repair_mesh(TriMesh& mesh, const MeshRepairOptions& o = {});

// The report repair_mesh would give, the mesh untouched (for --strict modes that refuse a
// defective mesh instead of repairing it).
MeshRepairReport inspect_mesh(const TriMesh& mesh, const MeshRepairOptions& o = {});

// The unit factor (1, 10, 25.4 or 1000: mm, cm, inch, m) that brings a mesh whose bounding-box
// diagonal should be about expected_size_mm to millimetres: the one whose scaled diagonal is
// nearest to expected_size_mm (in ratio), and 1 whenever the diagonal is already within a
// factor of 3 of it. Throws InvalidArgument for an empty or non-finite mesh or a size <= 0.
double guess_unit_scale(const TriMesh& mesh, double expected_size_mm);

}  // namespace sculptor
