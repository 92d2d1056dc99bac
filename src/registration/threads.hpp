#pragma once
// Private: the OpenMP thread count an options struct asks for (0 = all available).
#include <omp.h>

namespace sculptor::registration::detail {
inline int thread_count(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }
}  // namespace sculptor::registration::detail
