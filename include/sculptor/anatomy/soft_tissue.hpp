#pragma once
// Soft-tissue thickness at the standard craniofacial landmarks of the 2023 T-Table (Hona &
// Stephan 2024), measured on a Subject and compared with published norms (issue #16,
// docs/anatomy.md "Soft-tissue thickness against the 2023 T-Table").
//
//   auto norms = sculptor::anatomy::read_thickness_norms(root / "anatomy/soft_tissue_thickness.csv");
//   auto subject = sculptor::anatomy::generate_subject(sculptor::anatomy::AnatomyParams{});
//   for (const auto& m : sculptor::anatomy::soft_tissue_thickness(subject))
//     fmt::print("{} {:.1f} mm\n", m.point.label(), m.along_normal_mm);
//
// The bone points are found from the subject's named skeletal landmarks and the geometry of the
// bone meshes only (never from vertex ids of a particular topology), so that the procedural
// bones and real CT-derived bones in the model frame give comparable points.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy {

// One row of a soft-tissue thickness table.
struct ThicknessNorm {
  std::string code;  // T-Table short code ("pg", "sM2", "n"); "" where a row has none (e.g.
                     // "frontal eminence")
  std::string name;  // the landmark column as written ("pogonion (pg-pg')", "gonion L")
  double mean_mm = 0.0;
  double sd_mm = 0.0;
  int n = 0;            // 0 where the table gives none
  std::string sex;      // "pooled", "F", "M"
  std::string source;   // "T23", "P23", "M22"
  std::string side;     // "left", "right" or "" (from a trailing " L" / " R")
};

// Reads a CSV with the header `landmark,mean_mm,sd_mm,n,sex,source`
// (../shared/data/anatomy/soft_tissue_thickness.csv). The code is the bone abbreviation in the
// parentheses ("(pg-pg')" -> "pg"); where the bone and skin abbreviations differ the skin one
// names the point ("(ss-sn')" -> "ss", "(ecm2-sM2')" -> "sM2", "(pr-ls')" -> "pr"): the rule
// is the skin abbreviation without its prime when the bone one is shared by two rows (ecm2),
// else the bone one. Rows without parentheses get their code from the landmark name
// ("pogonion" -> "pg", "labrale superius (prosthion)" -> "pr"). Throws IoError when the file
// cannot be read and FormatError naming the file and line for a bad header, a wrong field
// count, a number that does not parse or a negative mean / SD.
std::vector<ThicknessNorm> read_thickness_norms(const std::filesystem::path& path);

enum class Side { Midline, Left, Right };
const char* to_string(Side side);

// A bone point of a T-Table landmark and the direction the depth is measured in.
struct BonePoint {
  std::string code;  // T-Table code ("go")
  std::string name;  // "gonion"
  Side side = Side::Midline;
  Part part = Part::Mandible;  // the bone it lies on
  bool on_bone = true;  // false for n: the subject's nasion (the cranium is not a mesh)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();   // on the bone surface, model frame, mm
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit, outward from bone toward skin
  std::string label() const;  // "go_left", "pg"
};

// The 19 T-Table landmarks that lie on the mandible or maxilla (bilateral ones on both sides,
// 31 points): ss mp pr id sm pg gn me n (midline), mio ac go zy sC iC sM2 iM2 mr mmb (left and
// right). Rules (docs/anatomy.md): each point is built from named skeletal landmarks
// (A_point, prosthion, infradentale, B_point, pogonion, gnathion, menton, orbitale_*,
// ANS, zygion_*, gonion_*, condylion_*, coronoid_tip_*, sigmoid_notch_*) and the bone
// surface (the largest connected piece of each jaw mesh; other pieces are crowns), then moved
// onto the outermost bone surface along the landmark's outward direction. The direction is the
// bone's interpolated vertex normal there (in the sagittal plane for midline points), except
// n (Subject::nasion, forward +Z), pr / id (forward +Z: the crest normal runs along the teeth), ac
// (45 degrees lateral of forward) and go (halfway between the angle's normal and lateral). Throws InvalidArgument naming a
// missing landmark.
std::vector<BonePoint> ttable_bone_points(const Subject& subject);

struct ThicknessMeasure {
  BonePoint point;
  // Distance from the bone point along point.direction to the first skin crossing (the T-Table
  // method: depth perpendicular to the bone surface). Negative when the bone point lies outside
  // the skin (the first crossing is behind it). When the line meets no skin at all, it is the
  // closest-point distance and hit is false.
  double along_normal_mm = 0.0;
  bool hit = false;
  Eigen::Vector3d skin_point = Eigen::Vector3d::Zero();  // the crossing (closest point if !hit)
  // Distance from the bone point to the closest point of the skin surface (a lower bound of the
  // depth in any direction).
  double closest_mm = 0.0;
};

// Thickness at every ttable_bone_points() point, on subject.face.
std::vector<ThicknessMeasure> soft_tissue_thickness(const Subject& subject);
// The same for given bone points (e.g. to measure one subject's points on another face).
std::vector<ThicknessMeasure> soft_tissue_thickness(const TriMesh& face,
                                                    const std::vector<BonePoint>& points);

}  // namespace sculptor::anatomy
