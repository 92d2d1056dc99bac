#pragma once
// One exception hierarchy for the whole library (STYLE.md "Errors").
// A message names the file, the field, what was found and what was expected.
#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace sculptor {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// The file system refused: missing file, unreadable, cannot write.
class IoError : public Error {
 public:
  using Error::Error;
};
// A file's bytes do not form what its format promises.
class FormatError : public Error {
 public:
  using Error::Error;
};
// A caller passed a value outside the documented domain.
class InvalidArgument : public Error {
 public:
  using Error::Error;
};
// A computation produced NaN/Inf or failed to converge.
class NumericalError : public Error {
 public:
  using Error::Error;
};

}  // namespace sculptor

// Throws ExceptionType with a fmt-formatted message when cond is false.
#define SCULPTOR_CHECK(cond, ExceptionType, ...)                \
  do {                                                          \
    if (!(cond)) throw ExceptionType(fmt::format(__VA_ARGS__)); \
  } while (0)
