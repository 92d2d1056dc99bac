#pragma once
// The OpenMP thread count an options struct asks for: 0 (or negative) = all available.
#include <omp.h>

namespace sculptor {
inline int thread_count(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }
}  // namespace sculptor
