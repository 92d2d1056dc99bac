#pragma once
// A value derived once from a set of real templates (a property of their topology: the face's
// held warp centres, the identity projector, the jaw weight field), cached for as long as the
// templates live. One cache per (T, Make): each call site's lambda type gets its own.
#include <map>
#include <memory>
#include <mutex>
#include <utility>

#include "sculptor/anatomy/templates.hpp"

namespace sculptor::anatomy::detail {

template <class T, class Make>
const T& per_templates(const std::shared_ptr<const RealTemplates>& t, Make&& make) {
  static std::mutex mutex;
  static std::map<const RealTemplates*, std::pair<std::weak_ptr<const RealTemplates>, T>> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(t.get());
  // An expired entry's address may have been reused by new templates: rebuilt then.
  if (it == cache.end() || it->second.first.expired())
    it = cache.insert_or_assign(t.get(), std::make_pair(std::weak_ptr<const RealTemplates>(t), T(make(*t)))).first;
  return it->second.second;
}

}  // namespace sculptor::anatomy::detail
