#pragma once
// The `sculptor` command's progress display (core/progress.hpp's sink): on a terminal a bar
// redrawn in place on stderr with the rate and the ETA; otherwise (a log, a pipe) a plain line
// at most every 10 s and at the end of each task. --quiet installs none.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "sculptor/core/progress.hpp"

namespace sculptor::cli {

class ProgressBar : public ProgressSink {
 public:
  // tty: draw a bar (else plain lines). Tasks shorter than `quiet_below` show nothing.
  ProgressBar(std::FILE* out, bool tty,
              std::chrono::milliseconds quiet_below = std::chrono::milliseconds(2000));
  ~ProgressBar() override;
  void begin(const std::string& task, std::int64_t total) override;
  void update(std::int64_t done) override;
  void end() override;

  // "1h02m", "3m07s", "12s"
  static std::string format_duration(double seconds);

 private:
  struct Task {
    std::string name;
    std::int64_t total = 0, done = 0;
    std::chrono::steady_clock::time_point start, last_draw;
    bool shown = false;
  };
  void draw(Task& t, bool final_line);
  std::FILE* out_;
  bool tty_;
  std::chrono::milliseconds quiet_below_;
  std::mutex mutex_;
  std::vector<Task> tasks_;
  bool line_open_ = false;  // a bar is on the terminal's current line
};

}  // namespace sculptor::cli
