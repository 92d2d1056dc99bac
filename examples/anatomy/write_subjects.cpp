// Writes one class I, II and III subject into OUT/class_{I,II,III} (not built by default):
//   write_subjects OUT [seed]
#include <cstdio>
#include <string>

#include "sculptor/anatomy/anatomy.hpp"

int main(int argc, char** argv) {
  using namespace sculptor::anatomy;
  if (argc < 2) {
    std::fprintf(stderr, "usage: write_subjects OUT [seed]\n");
    return 2;
  }
  const std::uint64_t seed = argc > 2 ? std::stoull(argv[2]) : 1;
  for (SkeletalClass cls : {SkeletalClass::I, SkeletalClass::II, SkeletalClass::III}) {
    const Subject s = generate_subject(sample_params(seed, cls));
    const Measurements m = measure(s);
    write_subject(std::string(argv[1]) + "/class_" + to_string(cls), s);
    std::printf("class %s: SNA %.2f SNB %.2f ANB %.2f gonial %.2f RH %.2f MW %.2f CoCo %.2f | V %ld %ld %ld\n",
                to_string(cls), m.sna_deg, m.snb_deg, m.anb_deg, m.gonial_angle_deg, m.ramus_height_mm,
                m.bigonial_width_mm, m.bicondylar_width_mm, static_cast<long>(s.mandible.V.rows()),
                static_cast<long>(s.maxilla.V.rows()), static_cast<long>(s.face.V.rows()));
  }
}
