// CT segmentation (segment.hpp for the steps): a composition of the steps' functions, each timed
// in the report. The steps: intensity_levels.hpp (1), skin.hpp (head region, skin), bone.hpp
// (mask, surfaces), jaw_separation.hpp (3), model_cut.hpp (6). The mask operations are written on
// plain uint8/int32 arrays rather than with ITK filters (masks.hpp says why); the exact distance
// transform is anatomy::inside_depth_mm; the surfaces are VTK (surface.cpp).
#include "sculptor/volume/segment.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>

#include "sculptor/core/error.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/volume/bone.hpp"
#include "sculptor/volume/intensity_levels.hpp"
#include "sculptor/volume/jaw_separation.hpp"
#include "sculptor/volume/model_cut.hpp"
#include "sculptor/volume/skin.hpp"

namespace sculptor::volume {
namespace {

// Times the steps into SegmentReport::timings_s and announces each (SegmentOptions::progress).
class StepTimer {
 public:
  StepTimer(SegmentReport& report, const SegmentOptions& options) : report_(report), options_(options) {}
  void begin(const std::string& next) {
    const Clock::time_point now = Clock::now();
    if (!step_.empty()) report_.timings_s.emplace_back(step_, std::chrono::duration<double>(now - t0_).count());
    t0_ = now;
    step_ = next;
    if (!next.empty()) {
      spdlog::debug("ct segment: {}", next);
      if (options_.progress) options_.progress(next);
    }
  }
  void end() { begin(""); }

 private:
  using Clock = std::chrono::steady_clock;
  SegmentReport& report_;
  const SegmentOptions& options_;
  Clock::time_point t0_ = Clock::now();
  std::string step_;
};

void append(std::vector<std::string>& to, const std::vector<std::string>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

// The bone crop's labels pasted onto the skin mask (1 = soft tissue), on the CT's grid.
VolumeU8 label_volume(const SkinMask& skin, const BoneMask& bone, const VolumeU8& bone_labels) {
  VolumeU8 out = skin.solid;
  for (std::uint8_t& v : out.voxels) v = v ? 1 : 0;
  const VolumeU8& lab = bone_labels;
  for (int k = 0; k < lab.dims.z(); ++k)
    for (int j = 0; j < lab.dims.y(); ++j)
      for (int i = 0; i < lab.dims.x(); ++i) {
        const std::uint8_t l = lab.at(i, j, k);
        if (l) out.at(i + bone.first_voxel.x(), j + bone.first_voxel.y(), k + bone.first_voxel.z()) = l;
      }
  return out;
}

}  // namespace

int SegmentOptions::num_threads() const { return thread_count(threads); }

nlohmann::json SegmentReport::to_json() const {
  nlohmann::json j;
  j["histogram"] = {{"air_peak_hu", air_peak_hu}, {"soft_tissue_peak_hu", soft_peak_hu},
                    {"cortical_peak_hu", cortical_peak_hu}};
  j["thresholds"] = {{"bone_otsu_hu", bone_threshold_hu}, {"bone_iso_hu", bone_iso_hu},
                     {"skin_iso_hu", skin_iso_hu}};
  j["volumes_ml"] = {{"mandible", mandible_ml}, {"maxilla", maxilla_ml}, {"cranium", cranium_ml},
                     {"head", head_ml}, {"removed_bone", removed_ml}, {"objects_outside_head", objects_removed_ml}};
  j["vertices"] = {{"mandible", mandible_vertices}, {"maxilla", maxilla_vertices},
                   {"cranium", cranium_vertices}, {"face", face_vertices}};
  j["seeds"] = seeds;
  nlohmann::json t = nlohmann::json::array();
  double total = 0;
  for (const auto& [name, s] : timings_s) {
    t.push_back({{"step", name}, {"seconds", s}});
    total += s;
  }
  j["timings"] = t;
  j["total_seconds"] = total;
  j["warnings"] = warnings;
  if (!intensity.is_null()) j["intensity"] = intensity;
  if (!orientation.is_null()) j["orientation"] = orientation;
  if (!model_fit.is_null()) j["model_fit"] = model_fit;
  return j;
}

Segmentation segment_ct(const VolumeI16& ct_in, const SegmentOptions& o) {
  SCULPTOR_CHECK(ct_in.dims.minCoeff() > 0 && ct_in.voxels.size() == ct_in.num_voxels(),
                 InvalidArgument, "segment_ct: empty volume ({}x{}x{})", ct_in.dims.x(),
                 ct_in.dims.y(), ct_in.dims.z());
  SCULPTOR_CHECK(o.min_component_ml >= 0 && o.attach_mm >= 0 && o.smoothing_iterations >= 0,
                 InvalidArgument, "SegmentOptions: min_component_ml, attach_mm, smoothing_iterations must be >= 0");
  Segmentation out;
  SegmentReport& rep = out.report;
  StepTimer timer(rep, o);

  timer.begin("histogram");
  const PreparedCt prepared = prepare_ct(ct_in, o);
  const VolumeI16& ct = prepared.hu;
  const IntensityLevels& lv = prepared.levels;
  append(rep.warnings, prepared.warnings);
  rep.intensity = prepared.intensity;
  rep.orientation = prepared.orientation;
  rep.air_peak_hu = lv.air_peak_hu;
  rep.soft_peak_hu = lv.soft_peak_hu;
  rep.cortical_peak_hu = lv.cortical_peak_hu;
  rep.skin_iso_hu = lv.skin_iso_hu;
  rep.bone_iso_hu = lv.bone_iso_hu;
  rep.bone_threshold_hu = lv.bone_threshold_hu;
  const double voxel_ml = ct.spacing_mm.prod() / 1000.0;

  timer.begin("head region");
  const HeadRegion head = head_region(ct, lv, o);
  rep.objects_removed_ml = head.objects_removed_ml;
  append(rep.warnings, head.warnings);
  timer.begin("bone mask");
  BoneMask bone = bone_mask(ct, head.mask, lv);
  timer.begin("marrow filling");
  fill_marrow(bone, lv);

  timer.begin("jaw separation");
  JawLabels jaws = separate_jaws(bone, lv, o);
  VolumeU8& lab = jaws.labels;
  rep.seeds = jaws.seeds;
  append(rep.warnings, jaws.warnings);
  rep.removed_ml = jaws.removed_ml;
  rep.mandible_ml = jaws.mandible_ml;
  rep.maxilla_ml = jaws.maxilla_ml;

  timer.begin("mandible surface");
  if (o.separate_jaws) out.mandible = bone_surface(bone, lab, CtLabel::Mandible, lv, o);
  timer.begin("maxilla surface");
  out.maxilla = bone_surface(bone, lab, CtLabel::Maxilla, lv, o);
  if (o.model != nullptr && o.separate_jaws) {
    timer.begin("model fit");
    out.skull = fit_skull(*o.model, out.mandible, out.maxilla, o.guide);
    rep.model_fit = out.skull.to_json();
  }
  if (out.skull.fitted) {
    bool mandible_changed = false;  // re-contoured once, after the re-split and the other-bone cut
    if (o.guide.resplit) {
      timer.begin("jaw split by the model");
      const JawResplit r = resplit_jaws_by_model(lab, *o.model, out.skull, o.guide, o.num_threads());
      const double to_max = static_cast<double>(r.mandible_to_maxilla), to_mand = static_cast<double>(r.maxilla_to_mandible);
      rep.model_fit["resplit_ml"] = {{"mandible_to_maxilla", to_max * voxel_ml}, {"maxilla_to_mandible", to_mand * voxel_ml}};
      rep.mandible_ml += to_mand * voxel_ml - to_max * voxel_ml;
      rep.maxilla_ml += to_max * voxel_ml - to_mand * voxel_ml;
      mandible_changed = r.mandible_to_maxilla + r.maxilla_to_mandible > 0;
    }
    timer.begin("cranium cut");
    rep.cranium_ml = static_cast<double>(cut_cranium_by_model(lab, *o.model, out.skull, o.guide, o.num_threads())) * voxel_ml;
    rep.maxilla_ml -= rep.cranium_ml;
    const OtherBone other = remove_other_bone_by_model(lab, *o.model, out.skull, o.guide);
    rep.mandible_ml -= static_cast<double>(other.from_mandible) * voxel_ml;
    rep.cranium_ml -= static_cast<double>(other.from_cranium) * voxel_ml;
    rep.removed_ml += static_cast<double>(other.from_mandible + other.from_cranium) * voxel_ml;
    rep.model_fit["other_bone_ml"] = {{"from_mandible", static_cast<double>(other.from_mandible) * voxel_ml},
                                      {"from_cranium", static_cast<double>(other.from_cranium) * voxel_ml}};
    mandible_changed = mandible_changed || other.from_mandible > 0;
    timer.begin("mandible surface");
    if (mandible_changed) out.mandible = bone_surface(bone, lab, CtLabel::Mandible, lv, o);
    timer.begin("maxilla surface");
    out.maxilla = bone_surface(bone, lab, CtLabel::Maxilla, lv, o);
    timer.begin("cranium surface");
    out.cranium = bone_surface(bone, lab, CtLabel::Cranium, lv, o);
    timer.begin("landmarks");
    out.landmarks = place_landmarks(*o.model, out.skull, {{"mandible", &out.mandible}, {"maxilla", &out.maxilla}});
  } else if (o.model != nullptr && o.separate_jaws) {
    rep.warnings.push_back(fmt::format("model guide: {}; no cranium label, no landmarks", out.skull.reason));
  }
  rep.mandible_vertices = out.mandible.num_vertices();
  rep.maxilla_vertices = out.maxilla.num_vertices();
  rep.cranium_vertices = out.cranium.num_vertices();

  timer.begin("skin mask");
  const SkinMask skin = skin_mask(ct, head.mask, lv, o);
  rep.head_ml = skin.head_ml;
  timer.begin("skin surface");
  FaceSurface face = face_surface(ct, skin, lv, out.mandible, out.skull, o);
  out.face = std::move(face.face);
  append(rep.warnings, face.warnings);
  rep.face_vertices = out.face.num_vertices();

  timer.begin("labels");
  out.labels = label_volume(skin, bone, lab);
  timer.end();
  return out;
}

}  // namespace sculptor::volume
