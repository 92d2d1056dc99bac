#include "sculptor/core/progress.hpp"

namespace sculptor {
namespace {
std::atomic<ProgressSink*> g_sink{nullptr};
}

void set_progress_sink(ProgressSink* sink) {
  g_sink.store(sink);
}
ProgressSink* progress_sink() {
  return g_sink.load();
}

ProgressTask::ProgressTask(const std::string& task, std::int64_t total) : sink_(progress_sink()) {
  if (sink_) sink_->begin(task, total);
}

ProgressTask::~ProgressTask() {
  if (sink_) sink_->end();
}

void ProgressTask::advance(std::int64_t units) {
  const std::int64_t done = done_.fetch_add(units) + units;
  if (sink_) sink_->update(done);
}

}  // namespace sculptor
