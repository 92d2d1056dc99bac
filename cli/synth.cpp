#include <chrono>

#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::cli {

Run add_synth(CLI::App& app) {
  auto* cmd = app.add_subcommand("synth", "Synthetic anatomy (the virtual LUCY)");
  cmd->require_subcommand(1);
  auto* subj = cmd->add_subcommand("subject", "Generate procedural subjects (mandible, maxilla, face)");
  subj->footer(
      "Writes DIR/<class>_<seed>/ with mandible.ply, maxilla.ply, face.ply (fixed topology: vertex\n"
      "i is the same anatomical point in every subject), landmarks.mrk.json (29 skeletal + 15\n"
      "facial points, LPS), params.json and measurements.json (measured from the geometry).\n\n"
      "Example:\n  sculptor synth subject --class III --seed 4 --count 2 -o out/subjects");
  struct Options {
    std::string out, cls = "mix";
    std::uint64_t seed = 0;
    int count = 1;
  };
  auto o = std::make_shared<Options>();
  subj->add_option("-o,--output", o->out, "Output folder")->required();
  subj->add_option("--class", o->cls, "Skeletal class I, II, III, or mix (60/30/10 %)")
      ->check(CLI::IsMember({"I", "II", "III", "mix"}));
  subj->add_option("--seed", o->seed, "First seed");
  subj->add_option("--count", o->count, "Number of subjects")->check(CLI::PositiveNumber);
  return [o] {
    const auto t0 = std::chrono::steady_clock::now();
    for (int n = 0; n < o->count; ++n) {
      const std::uint64_t seed = o->seed + static_cast<std::uint64_t>(n);
      const anatomy::AnatomyParams params =
          o->cls == "mix" ? anatomy::sample_params(seed)
                          : anatomy::sample_params(seed, o->cls == "I"    ? anatomy::SkeletalClass::I
                                                         : o->cls == "II" ? anatomy::SkeletalClass::II
                                                                          : anatomy::SkeletalClass::III);
      const anatomy::Subject subject = anatomy::generate_subject(params);
      const anatomy::Measurements m = anatomy::measure(subject);
      const std::string name =
          fmt::format("{}_{:04d}", anatomy::to_string(anatomy::skeletal_class_of_anb(m.anb_deg)), seed);
      anatomy::write_subject(std::filesystem::path(o->out) / name, subject);
      spdlog::info("synth subject {}/{}: {} (ANB {:.1f} deg, gonial {:.1f} deg, ramus {:.1f} mm)", n + 1,
                   o->count, name, m.anb_deg, m.gonial_angle_deg, m.ramus_height_mm);
    }
    spdlog::info("synth subject: {} subject(s) in {:.1f} s -> {}", o->count,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
