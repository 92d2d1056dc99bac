#include "progress_bar.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace sculptor::cli {
namespace {
using Clock = std::chrono::steady_clock;
constexpr auto kTtyInterval = std::chrono::milliseconds(100);
constexpr auto kLineInterval = std::chrono::seconds(10);
constexpr int kBarWidth = 28;
}  // namespace

ProgressBar::ProgressBar(std::FILE* out, bool tty, std::chrono::milliseconds quiet_below)
    : out_(out), tty_(tty), quiet_below_(quiet_below) {}

ProgressBar::~ProgressBar() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (line_open_) std::fputc('\n', out_);
}

std::string ProgressBar::format_duration(double s) {
  if (!(s >= 0) || s > 1e7) return "?";
  const auto t = static_cast<long>(s + 0.5);
  if (t >= 3600) return fmt::format("{}h{:02d}m", t / 3600, (t % 3600) / 60);
  if (t >= 60) return fmt::format("{}m{:02d}s", t / 60, t % 60);
  return fmt::format("{}s", t);
}

void ProgressBar::begin(const std::string& task, std::int64_t total) {
  std::lock_guard<std::mutex> lock(mutex_);
  Task t;
  t.name = task;
  t.total = std::max<std::int64_t>(total, 0);
  t.start = t.last_draw = Clock::now();
  tasks_.push_back(std::move(t));
}

void ProgressBar::update(std::int64_t done) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (tasks_.empty()) return;
  Task& t = tasks_.back();
  t.done = std::max(t.done, done);
  const auto now = Clock::now();
  if (now - t.start < quiet_below_) return;
  if (now - t.last_draw < (tty_ ? std::chrono::duration_cast<Clock::duration>(kTtyInterval)
                                : std::chrono::duration_cast<Clock::duration>(kLineInterval)) &&
      t.shown)
    return;
  draw(t, false);
}

void ProgressBar::end() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (tasks_.empty()) return;
  Task& t = tasks_.back();
  if (t.shown) draw(t, true);
  tasks_.pop_back();
}

void ProgressBar::draw(Task& t, bool final_line) {
  const auto now = Clock::now();
  t.last_draw = now;
  t.shown = true;
  const double elapsed = std::chrono::duration<double>(now - t.start).count();
  std::string count, eta;
  double fraction = -1;
  if (t.total > 0) {
    fraction = std::clamp(static_cast<double>(t.done) / static_cast<double>(t.total), 0.0, 1.0);
    count = fmt::format("{}/{} {:3.0f}%", t.done, t.total, 100 * fraction);
    if (final_line)
      eta = fmt::format("in {}", format_duration(elapsed));
    else if (t.done > 0)
      eta = fmt::format("ETA {}", format_duration(elapsed * (1 - fraction) / fraction));
    else
      eta = "ETA ?";
  } else {
    count = fmt::format("{}", t.done);
    eta = format_duration(elapsed);
  }
  if (tty_) {
    std::string bar;
    if (fraction >= 0) {
      const int fill = static_cast<int>(fraction * kBarWidth + 0.5);
      // (appends, not operator+: GCC 12 warns falsely about the temporaries' memcpy, -Wrestrict)
      bar.reserve(kBarWidth + 3);
      bar += '[';
      bar.append(static_cast<std::size_t>(fill), '#');
      bar.append(static_cast<std::size_t>(kBarWidth - fill), '-');
      bar += "] ";
    }
    // \r + clear to the end of the line: a shorter line leaves no tail of the longer one.
    fmt::print(out_, "\r\033[K{} {}{} {}", t.name, bar, count, eta);
    if (final_line) {
      std::fputc('\n', out_);
      line_open_ = false;
    } else {
      line_open_ = true;
    }
  } else {
    fmt::print(out_, "{}: {} {}\n", t.name, count, eta);
  }
  std::fflush(out_);
}

}  // namespace sculptor::cli
