#pragma once
// Private RFC 4180 CSV reading and quoting, shared by the landmark CSV and Slicer .fcsv files
// (landmark names may hold commas or quotes).
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "io/text_scan.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::io::detail {

class CsvReader {
 public:
  CsvReader(std::string_view text, const std::filesystem::path& path) : text_(text), path_(path) {}

  // Reads the next record into `fields`; false at the end of the text. A quoted field may span
  // lines. `line()` is the 1-based line where the record starts.
  bool next(std::vector<std::string>& fields) {
    fields.clear();
    if (pos_ >= text_.size()) return false;
    record_line_ = line_;
    std::string field;
    bool quoted_field = false;
    while (true) {
      if (pos_ >= text_.size()) {
        fields.push_back(std::move(field));
        return true;
      }
      const char c = text_[pos_];
      if (c == '"' && field.empty() && !quoted_field) {
        quoted_field = true;
        ++pos_;
        read_quoted(field);
        continue;
      }
      if (c == ',') {
        fields.push_back(std::move(field));
        field.clear();
        quoted_field = false;
        ++pos_;
        continue;
      }
      if (c == '\n' || c == '\r') {
        pos_ += (c == '\r' && pos_ + 1 < text_.size() && text_[pos_ + 1] == '\n') ? 2 : 1;
        ++line_;
        fields.push_back(std::move(field));
        return true;
      }
      if (quoted_field) {
        throw FormatError(
            fmt::format("{}: line {}: character '{}' after a closing quote, "
                        "expected ',' or the end of the line",
                        path_.string(), line_, c));
      }
      field += c;
      ++pos_;
    }
  }
  int line() const { return record_line_; }

 private:
  void read_quoted(std::string& field) {
    const int start_line = line_;
    while (pos_ < text_.size()) {
      const char c = text_[pos_++];
      if (c == '"') {
        if (pos_ < text_.size() && text_[pos_] == '"') {
          field += '"';
          ++pos_;
          continue;
        }
        return;
      }
      if (c == '\n') ++line_;
      field += c;
    }
    throw FormatError(fmt::format("{}: line {}: quoted field never closes, expected a '\"'",
                                  path_.string(), start_line));
  }

  std::string_view text_;
  const std::filesystem::path& path_;
  std::size_t pos_ = 0;
  int line_ = 1;
  int record_line_ = 1;
};

// A record of only blanks (or nothing) carries no data.
inline bool is_empty_record(const std::vector<std::string>& fields) {
  return fields.size() == 1 && trim(fields[0]).empty();
}

// Quotes a field when a reader would otherwise split or trim it.
inline std::string csv_field(std::string_view s) {
  const bool needs =
      s.find_first_of(",\"\r\n") != std::string_view::npos ||
      (!s.empty() && (is_blank(s.front()) || is_blank(s.back()) || s.front() == '#'));
  if (!needs) return std::string(s);
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
  return out;
}

}  // namespace sculptor::io::detail
