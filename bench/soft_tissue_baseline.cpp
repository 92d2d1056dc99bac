// Soft-tissue thickness of generated heads against the 2023 T-Table (docs/anatomy.md):
//   build/release/bin/soft_tissue_baseline [csv] [--heads N] [--coarse] [--points] [--real]
// prints (a) the mean head AnatomyParams{} per code vs T23 and (b) N heads sample_params(1..N)
// per code: mean and SD of the depth along the bone normal vs T23's mean and SD.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "sculptor/anatomy/soft_tissue.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace an = sculptor::anatomy;

namespace {

// Per code: the mean over sides of along_normal_mm (and of closest_mm).
std::map<std::string, std::pair<double, double>> per_code(const std::vector<an::ThicknessMeasure>& ms) {
  std::map<std::string, std::pair<double, double>> sum;
  std::map<std::string, int> count;
  for (const auto& m : ms) {
    sum[m.point.code].first += m.along_normal_mm;
    sum[m.point.code].second += m.closest_mm;
    ++count[m.point.code];
  }
  for (auto& [code, v] : sum) {
    v.first /= count[code];
    v.second /= count[code];
  }
  return sum;
}

}  // namespace

int main(int argc, char** argv) {
  std::string csv = "../shared/data/anatomy/soft_tissue_thickness.csv";
  int heads = 100;
  bool coarse = false, points = false, real = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--heads") && i + 1 < argc) heads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--coarse")) coarse = true;
    else if (!std::strcmp(argv[i], "--points")) points = true;
    else if (!std::strcmp(argv[i], "--real")) real = true;  // on the real-anatomy templates
    else csv = argv[i];
  }
  const auto norms = an::read_thickness_norms(csv);
  std::map<std::string, an::ThicknessNorm> t23;
  std::vector<std::string> order;
  for (const auto& n : norms)
    if (n.source == "T23") {
      t23[n.code] = n;
      order.push_back(n.code);
    }
  an::AnatomyOptions opt;
  if (coarse) opt.resolution = an::AnatomyResolution::coarse();
  if (real) {
    const auto root = sculptor::templates::find_data_root();
    if (root.empty()) {
      std::fprintf(stderr, "soft_tissue_baseline --real: no ../shared/data (or $SCULPTOR_DATA_DIR)\n");
      return 2;
    }
    opt.templates = sculptor::templates::load_or_build_real_templates(root);
  }
  const an::Subject mean_head = an::generate_subject(an::AnatomyParams{}, opt);
  const auto mean_ms = an::soft_tissue_thickness(mean_head);
  if (points)
    for (const auto& m : mean_ms)
      fmt::print("{:10s} pos ({:6.1f} {:6.1f} {:6.1f}) dir ({:5.2f} {:5.2f} {:5.2f}) along {:6.2f}{} closest {:6.2f} skin ({:6.1f} {:6.1f} {:6.1f})\n",
                 m.point.label(), m.point.position.x(), m.point.position.y(), m.point.position.z(),
                 m.point.direction.x(), m.point.direction.y(), m.point.direction.z(),
                 m.along_normal_mm, m.hit ? "" : "*", m.closest_mm, m.skin_point.x(),
                 m.skin_point.y(), m.skin_point.z());
  const auto mean_codes = per_code(mean_ms);
  fmt::print("(a) mean head AnatomyParams{{}}, {} resolution: depth along the bone normal (closest skin point)\n\n",
             real ? "real templates" : coarse ? "coarse" : "full");
  fmt::print("| code | measured mm | closest mm | T23 mean ± SD | within 1 SD |\n|---|---|---|---|---|\n");
  int within_mean = 0, measured = 0;
  for (const auto& code : order) {
    const auto& n = t23[code];
    auto it = mean_codes.find(code);
    if (it == mean_codes.end()) {
      fmt::print("| {} | — | — | {:.1f} ± {:.1f} | not measurable |\n", code, n.mean_mm, n.sd_mm);
      continue;
    }
    ++measured;
    const bool in = std::abs(it->second.first - n.mean_mm) <= n.sd_mm;
    within_mean += in;
    fmt::print("| {} | {:.1f} | {:.1f} | {:.1f} ± {:.1f} | {} |\n", code, it->second.first,
               it->second.second, n.mean_mm, n.sd_mm, in ? "yes" : "no");
  }
  fmt::print("\nwithin 1 SD: {} of {} measured ({} in the table)\n\n", within_mean, measured, order.size());

  std::map<std::string, std::vector<double>> values;
  std::map<std::string, int> misses;  // points whose line meets no skin (closest distance used)
  const auto t0 = std::chrono::steady_clock::now();
  for (int seed = 1; seed <= heads; ++seed) {
    const an::Subject s = an::generate_subject(an::sample_params(static_cast<std::uint64_t>(seed)), opt);
    const auto ms = an::soft_tissue_thickness(s);
    if (points)
      for (const auto& m : ms)
        if (m.point.code == "mmb" || m.point.code == "gn" || m.point.code == "id")
          fmt::print("seed {} {:10s} pos ({:6.1f} {:6.1f} {:6.1f}) dir ({:5.2f} {:5.2f} {:5.2f}) along {:6.2f}{} closest {:6.2f}\n", seed,
                     m.point.label(), m.point.position.x(), m.point.position.y(), m.point.position.z(),
                     m.point.direction.x(), m.point.direction.y(), m.point.direction.z(), m.along_normal_mm, m.hit ? "" : "*", m.closest_mm);
    for (const auto& m : ms) misses[m.point.code] += m.hit ? 0 : 1;
    for (const auto& [code, v] : per_code(ms)) values[code].push_back(v.first);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("(b) {} heads sample_params(1..{}), {} resolution ({:.1f} s): per code mean and SD of the depth along the bone normal\n\n",
             heads, heads, real ? "real templates" : coarse ? "coarse" : "full", secs);
  fmt::print("| code | mean mm | SD mm | median mm | min..max mm | T23 mean ± SD | mean within 1 SD | SD / T23 SD | no crossing |\n|---|---|---|---|---|---|---|---|---|\n");
  int within = 0;
  for (const auto& code : order) {
    const auto& n = t23[code];
    auto it = values.find(code);
    if (it == values.end()) continue;
    double mean = 0, lo = 1e300, hi = -1e300;
    for (double v : it->second) {
      mean += v;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    mean /= static_cast<double>(it->second.size());
    double var = 0;
    for (double v : it->second) var += (v - mean) * (v - mean);
    const double sd = std::sqrt(var / std::max<double>(1.0, static_cast<double>(it->second.size()) - 1.0));
    std::vector<double> sorted = it->second;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted[sorted.size() / 2];
    const bool in = std::abs(mean - n.mean_mm) <= n.sd_mm;
    within += in;
    fmt::print("| {} | {:.1f} | {:.1f} | {:.1f} | {:.1f}..{:.1f} | {:.1f} ± {:.1f} | {} | {:.2f} | {} |\n", code, mean,
               sd, median, lo, hi, n.mean_mm, n.sd_mm, in ? "yes" : "no", sd / n.sd_mm, misses[code]);
  }
  fmt::print("\nmean within 1 SD: {} of {} measured\n", within, measured);
  return 0;
}
