#pragma once
// Progress of long steps ("k of n done"), reported by the libraries and drawn by whoever
// installed a sink: the `sculptor` command draws a bar with an ETA on a terminal and plain lines
// otherwise. The libraries hold no terminal code; with no sink installed (the default) a report
// costs one atomic load and goes nowhere. The sink is process-wide because progress crosses
// every layer (a CLI loop, a learning stage, an evaluation experiment) and threading a pointer
// through each Options struct would add a field to all of them for one cross-cutting concern.
#include <atomic>
#include <cstdint>
#include <string>

namespace sculptor {

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  // A task of `total` units begins (0: unknown). Tasks nest; a sink shows the innermost.
  virtual void begin(const std::string& task, std::int64_t total) = 0;
  // `done` units of the innermost task are done. Called from any thread (OpenMP loops).
  virtual void update(std::int64_t done) = 0;
  // The innermost task ended.
  virtual void end() = 0;
};

// nullptr removes the sink. The sink must outlive every task begun on it.
void set_progress_sink(ProgressSink* sink);
ProgressSink* progress_sink();

// One task on the installed sink (if any), ended when it goes out of scope.
class ProgressTask {
 public:
  ProgressTask(const std::string& task, std::int64_t total);
  ~ProgressTask();
  ProgressTask(const ProgressTask&) = delete;
  ProgressTask& operator=(const ProgressTask&) = delete;
  // Thread-safe.
  void advance(std::int64_t units = 1);

 private:
  ProgressSink* sink_;
  std::atomic<std::int64_t> done_{0};
};

}  // namespace sculptor
