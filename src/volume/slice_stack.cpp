// DICOM slice stack -> regular grid. Gantry tilt: the table moves along the scanner axis while
// the slice planes are tilted, so each slice's position is shifted in its own plane relative to
// the last (an ITK series read keeps the first slice's origin and shears the anatomy). Uneven
// gaps: missing slices, or a scan protocol with thin slices at the skull base and thick ones
// above. Both are resampled onto an orthogonal grid with axes row, col, n.
#include "volume/slice_stack.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sculptor/core/error.hpp"

namespace sculptor::volume::detail {
namespace {

using Vec3 = std::array<double, 3>;

double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

Vec3 sub(const Vec3& a, const Vec3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}

// Bilinear sample of a slice at pixel coordinates (u, v); points up to half a pixel outside
// the footprint take the edge value, points further out are air.
float sample(const Slice& s, int cols, int rows, double u, double v, float outside) {
  if (u < -0.5 || v < -0.5 || u > cols - 0.5 || v > rows - 0.5) return outside;
  u = std::clamp(u, 0.0, cols - 1.0);
  v = std::clamp(v, 0.0, rows - 1.0);
  const int i0 = std::min(static_cast<int>(u), std::max(cols - 2, 0));
  const int j0 = std::min(static_cast<int>(v), std::max(rows - 2, 0));
  const int i1 = std::min(i0 + 1, cols - 1), j1 = std::min(j0 + 1, rows - 1);
  const double fu = u - i0, fv = v - j0;
  const float* p = s.hu.data();
  const auto at = [&](int i, int j) {
    return static_cast<double>(p[static_cast<std::size_t>(j) * cols + i]);
  };
  return static_cast<float>((1 - fv) * ((1 - fu) * at(i0, j0) + fu * at(i1, j0)) +
                            fv * ((1 - fu) * at(i0, j1) + fu * at(i1, j1)));
}

}  // namespace

void SliceStackOptions::validate() const {
  SCULPTOR_CHECK(uneven_tolerance >= 0 && tilt_tolerance_px >= 0 && large_gap_factor >= 1 &&
                     std::isfinite(outside_hu),
                 InvalidArgument,
                 "SliceStackOptions: uneven_tolerance {} and tilt_tolerance_px {} must be >= 0, "
                 "large_gap_factor {} >= 1",
                 uneven_tolerance, tilt_tolerance_px, large_gap_factor);
}

double stack_tilt_deg(const std::vector<Vec3>& positions, const Vec3& row, const Vec3& col) {
  if (positions.size() < 2) return 0;
  const Vec3 n = cross(row, col);
  const auto [lo, hi] =
      std::minmax_element(positions.begin(), positions.end(),
                          [&](const Vec3& a, const Vec3& b) { return dot(a, n) < dot(b, n); });
  const Vec3 t = sub(*hi, *lo);
  const double along = dot(t, n), length = std::sqrt(dot(t, t));
  if (length <= 0) return 0;
  return std::acos(std::clamp(std::abs(along) / length, 0.0, 1.0)) * 180.0 / M_PI;
}

RawVolume assemble_slice_stack(SliceStack stack, const SliceStackOptions& o,
                               SliceStackReport& report, std::vector<std::string>& warnings) {
  o.validate();
  std::vector<Slice>& sl = stack.slices;
  SCULPTOR_CHECK(!sl.empty() && stack.cols > 0 && stack.rows > 0, FormatError,
                 "DICOM series has no slices");
  const std::size_t plane = static_cast<std::size_t>(stack.cols) * stack.rows;
  for (const Slice& s : sl)
    SCULPTOR_CHECK(s.hu.size() == plane, FormatError,
                   "{}: {} pixels, expected {}x{} as the series' first slice", s.file, s.hu.size(),
                   stack.cols, stack.rows);
  const Vec3 &row = stack.row_dir, &col = stack.col_dir;
  const Vec3 n = cross(row, col);
  const double si = stack.spacing_i_mm, sj = stack.spacing_j_mm;
  // Sorted by position along the normal (stable: the file order breaks no tie, duplicates throw).
  std::stable_sort(sl.begin(), sl.end(), [&](const Slice& a, const Slice& b) {
    return dot(a.position_mm, n) < dot(b.position_mm, n);
  });
  const std::size_t ns = sl.size();
  std::vector<double> d(ns), a(ns), b(ns);  // along n (mm); in-plane offset from slice 0 (pixels)
  for (std::size_t s = 0; s < ns; ++s) {
    const Vec3 off = sub(sl[s].position_mm, sl[0].position_mm);
    d[s] = dot(sl[s].position_mm, n);
    a[s] = dot(off, row) / si;
    b[s] = dot(off, col) / sj;
  }
  double min_gap = 0, max_gap = 0, in_plane_max_px = 0;
  for (std::size_t s = 1; s < ns; ++s) {
    const double g = d[s] - d[s - 1];
    SCULPTOR_CHECK(g > 1e-3, FormatError,
                   "duplicate slice position {:.3f} mm ({} and {}): two slices at one place", d[s],
                   sl[s - 1].file, sl[s].file);
    min_gap = s == 1 ? g : std::min(min_gap, g);
    max_gap = std::max(max_gap, g);
  }
  for (std::size_t s = 0; s < ns; ++s)
    in_plane_max_px = std::max(in_plane_max_px, std::hypot(a[s], b[s]));
  std::vector<Vec3> positions;
  for (const Slice& s : sl) positions.push_back(s.position_mm);
  report.tilt_deg = stack_tilt_deg(positions, row, col);
  report.min_gap_mm = min_gap;
  report.max_gap_mm = max_gap;
  const double mean_gap =
      ns > 1 ? (d[ns - 1] - d[0]) / static_cast<double>(ns - 1) : stack.single_slice_mm;
  const bool tilted = in_plane_max_px > o.tilt_tolerance_px;
  const bool uneven = ns > 1 && max_gap - min_gap > o.uneven_tolerance * mean_gap + 1e-3;

  RawVolume v;
  for (int r = 0; r < 3; ++r) {
    v.direction[3 * r + 0] = row[r];
    v.direction[3 * r + 1] = col[r];
    v.direction[3 * r + 2] = n[r];
  }
  if (!tilted && !uneven) {
    v.dims = {stack.cols, stack.rows, static_cast<int>(ns)};
    v.spacing = {si, sj, mean_gap};
    v.origin = sl[0].position_mm;
    v.voxels.reserve(plane * ns);
    for (const Slice& s : sl) v.voxels.insert(v.voxels.end(), s.hu.begin(), s.hu.end());
    report.spacing_mm = mean_gap;
    return v;
  }

  // Output spacing along n: the smallest gap, so that the most finely sampled part of the scan
  // (often the skull base) loses no detail; never below the in-plane spacing, which would add
  // voxels without information.
  const double sk = std::max(min_gap, std::min(si, sj));
  // A gap is "large" (missing slices?) against the series' typical gap, the median: a scan in
  // two thicknesses (ge-tilt: 4 mm at the skull base, 7 mm above) has no missing slice.
  std::vector<double> gaps;
  for (std::size_t s = 1; s < ns; ++s) gaps.push_back(d[s] - d[s - 1]);
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
  const double typical_gap = gaps.empty() ? sk : gaps[gaps.size() / 2];
  // In-plane extent: the union of the slices' footprints, on slice 0's pixel lattice (which the
  // tilt shifts by a fraction of a pixel per slice).
  const double a_lo = *std::min_element(a.begin(), a.end()),
               a_hi = *std::max_element(a.begin(), a.end());
  const double b_lo = *std::min_element(b.begin(), b.end()),
               b_hi = *std::max_element(b.begin(), b.end());
  const int i_lo = static_cast<int>(std::floor(a_lo + 1e-6)),
            i_hi = static_cast<int>(std::ceil(a_hi - 1e-6)) + stack.cols - 1;
  const int j_lo = static_cast<int>(std::floor(b_lo + 1e-6)),
            j_hi = static_cast<int>(std::ceil(b_hi - 1e-6)) + stack.rows - 1;
  // Along n: from the first slice to the last (the last output slice rounds to within half a
  // spacing of it and takes its values).
  const int nk = static_cast<int>(std::floor((d[ns - 1] - d[0]) / sk + 0.5)) + 1;
  v.dims = {i_hi - i_lo + 1, j_hi - j_lo + 1, nk};
  v.spacing = {si, sj, sk};
  for (int r = 0; r < 3; ++r)
    v.origin[r] = sl[0].position_mm[r] + i_lo * si * row[r] + j_lo * sj * col[r];
  const std::size_t out_plane = static_cast<std::size_t>(v.dims[0]) * v.dims[1];
  SCULPTOR_CHECK(
      out_plane * nk * sizeof(float) <= (std::uint64_t{8} << 30), FormatError,
      "{}: resampled grid {}x{}x{} is too large (spacing {:.3f} mm along the slice normal)",
      sl[0].file, v.dims[0], v.dims[1], nk, sk);
  v.voxels.assign(out_plane * nk, o.outside_hu);
  std::vector<int> lower(nk);  // slice below each output slice
  std::vector<double> t(nk);   // weight of the slice above
  int large = 0;
  for (int k = 0; k < nk; ++k) {
    const double dk = std::min(d[0] + k * sk, d[ns - 1]);
    std::size_t s = std::upper_bound(d.begin(), d.end(), dk) - d.begin();
    s = std::clamp<std::size_t>(s, 1, std::max<std::size_t>(ns - 1, 1)) - 1;
    lower[k] = static_cast<int>(s);
    t[k] = ns > 1 ? std::clamp((dk - d[s]) / (d[s + 1] - d[s]), 0.0, 1.0) : 0.0;
    if (ns > 1 && t[k] > 1e-6 && t[k] < 1 - 1e-6 && d[s + 1] - d[s] > o.large_gap_factor * typical_gap)
      ++large;
  }
#pragma omp parallel for schedule(dynamic)
  for (int k = 0; k < nk; ++k) {
    const std::size_t s0 = lower[k], s1 = std::min(s0 + 1, ns - 1);
    float* out = v.voxels.data() + static_cast<std::size_t>(k) * out_plane;
    for (int j = 0; j < v.dims[1]; ++j)
      for (int i = 0; i < v.dims[0]; ++i) {
        // The output point projected along n onto each neighbouring slice, in that slice's own
        // pixel coordinates (shifted by its in-plane offset: the tilt).
        const double u = i_lo + i, w = j_lo + j;
        const float lo = sample(sl[s0], stack.cols, stack.rows, u - a[s0], w - b[s0], o.outside_hu);
        const float hi =
            t[k] > 0 ? sample(sl[s1], stack.cols, stack.rows, u - a[s1], w - b[s1], o.outside_hu)
                     : lo;
        out[static_cast<std::size_t>(j) * v.dims[0] + i] =
            static_cast<float>((1 - t[k]) * lo + t[k] * hi);
      }
  }
  report.resampled = true;
  report.spacing_mm = sk;
  report.large_gap_slices = large;
  std::string why;
  if (tilted) why = fmt::format("gantry tilt {:.2f} degrees", report.tilt_deg);
  if (uneven)
    why += fmt::format("{}uneven slice gaps {:.3f}-{:.3f} mm", why.empty() ? "" : ", ", min_gap,
                       max_gap);
  warnings.push_back(
      fmt::format("{} slices resampled ({}) onto a regular {}x{}x{} grid, {:.3f} mm along the "
                  "slice normal",
                  ns, why, v.dims[0], v.dims[1], nk, sk));
  if (large > 0)
    warnings.push_back(
        fmt::format("{} of {} output slices interpolated across gaps wider than {:g}x the median gap "
                    "{:.3f} mm (largest gap {:.3f} mm): missing slices?",
                    large, nk, o.large_gap_factor, typical_gap, max_gap));
  return v;
}

}  // namespace sculptor::volume::detail
