// The header of a .npy file: the Python dict literal numpy writes, such as
// {'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }. Only that grammar is accepted;
// nothing is evaluated as Python.
#include <limits>

#include "io/npy_detail.hpp"

namespace sculptor::io::detail {
namespace {

std::string quote_excerpt(std::string_view text) {
  return fmt::format("'{}'", printable(text, 24));
}

class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& context)
      : text_(text), context_(context) {}

  NpyHeader parse() {
    NpyHeader header;
    bool seen_descr = false, seen_fortran = false, seen_shape = false;
    skip_space();
    expect('{', "'{' opening the header dict");
    skip_space();
    while (!at('}')) {
      const std::size_t key_pos = pos_;
      const std::string key = parse_string("a quoted key");
      skip_space();
      expect(':', "':' after the key");
      skip_space();
      bool* seen = key == "descr"           ? &seen_descr
                   : key == "fortran_order" ? &seen_fortran
                   : key == "shape"         ? &seen_shape
                                            : nullptr;
      if (seen == nullptr) {
        pos_ = key_pos;
        fail("key '" + key + "'", "only the keys 'descr', 'fortran_order' and 'shape'");
      }
      if (*seen) fail_field(key, "appears twice", "each key once");
      *seen = true;
      if (key == "descr") {
        parse_descr(header);
      } else if (key == "fortran_order") {
        header.fortran_order = parse_bool();
      } else {
        header.shape = parse_shape();
      }
      skip_space();
      if (!consume(',')) break;
      skip_space();
    }
    expect('}', "',' or '}' after a value");
    skip_space();
    if (pos_ != text_.size()) fail_here("only spaces and a newline after the dict");
    if (!seen_descr) fail_field("descr", "is missing", "a dtype string such as '<f8'");
    if (!seen_fortran) fail_field("fortran_order", "is missing", "True or False");
    if (!seen_shape) fail_field("shape", "is missing", "a tuple of dims");
    return header;
  }

 private:
  [[noreturn]] void fail(const std::string& found, std::string_view expected) const {
    throw FormatError(fmt::format("{}: .npy header: found {} at offset {}, expected {}", context_,
                                  found, pos_, expected));
  }
  [[noreturn]] void fail_here(std::string_view expected) const {
    fail(pos_ < text_.size() ? quote_excerpt(text_.substr(pos_)) : "the end of the header",
         expected);
  }
  [[noreturn]] void fail_field(std::string_view field, std::string_view found,
                               std::string_view expected) const {
    throw FormatError(fmt::format("{}: .npy header field '{}' {}, expected {}", context_, field,
                                  found, expected));
  }

  bool at(char c) const { return pos_ < text_.size() && text_[pos_] == c; }
  bool consume(char c) {
    if (!at(c)) return false;
    ++pos_;
    return true;
  }
  void expect(char c, std::string_view expected) {
    if (!consume(c)) fail_here(expected);
  }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }

  std::string parse_string(std::string_view expected) {
    if (!at('\'') && !at('"')) fail_here(expected);
    const char quote = text_[pos_++];
    const std::size_t end = text_.find(quote, pos_);
    if (end == std::string_view::npos) fail_here("a closing quote");
    const std::string_view body = text_.substr(pos_, end - pos_);
    if (body.find('\\') != std::string_view::npos) fail_here("a string without escapes");
    pos_ = end + 1;
    return std::string(body);
  }

  void parse_descr(NpyHeader& header) {
    if (at('[')) {
      fail_field("descr", "is a list of fields (a structured dtype)",
                 "a plain dtype: bool, int8-64, uint8-64, float32, float64 or object");
    }
    const std::string descr = parse_string("a dtype string such as '<f8'");
    std::string_view code = descr;
    char order = '=';
    if (!code.empty() && (code[0] == '<' || code[0] == '>' || code[0] == '|' || code[0] == '=')) {
      order = code[0];
      code.remove_prefix(1);
    }
    const auto dtype = dtype_from_code(code);
    if (!dtype) {
      fail_field(
          "descr", "is " + quote_excerpt(descr),
          "bool ('|b1'), int8-64 ('<i8'), uint8-64 ('<u4'), float32/64 ('<f8') or object ('|O')");
    }
    header.dtype = *dtype;
    header.big_endian = order == '>' && dtype_size(*dtype) > 1;
  }

  bool parse_bool() {
    if (text_.substr(pos_).starts_with("True")) {
      pos_ += 4;
      return true;
    }
    if (text_.substr(pos_).starts_with("False")) {
      pos_ += 5;
      return false;
    }
    fail_here("True or False for 'fortran_order'");
  }

  std::int64_t parse_dim() {
    const std::size_t start = pos_;
    const bool negative = consume('-');
    std::uint64_t value = 0;
    std::size_t digits = 0;
    while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') {
      const auto digit = static_cast<std::uint64_t>(text_[pos_] - '0');
      if (value > (std::uint64_t{1} << 62) / 5) {  // the next *10 would pass 2^63
        fail_field("shape", "has a dim " + quote_excerpt(text_.substr(start)), "dims below 2^63");
      }
      value = value * 10 + digit;
      ++pos_;
      ++digits;
    }
    if (digits == 0) fail_here("an integer dim");
    consume('L');  // Python 2 long suffix, still found in old files
    if (negative && value != 0) {
      fail_field("shape", fmt::format("has a negative dim -{}", value), "dims >= 0");
    }
    if (value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      fail_field("shape", fmt::format("has a dim {}", value), "dims below 2^63");
    }
    return static_cast<std::int64_t>(value);
  }

  std::vector<std::int64_t> parse_shape() {
    expect('(', "'(' opening the shape tuple");
    std::vector<std::int64_t> shape;
    skip_space();
    while (!at(')')) {
      if (shape.size() == kMaxDims) {
        fail_field("shape", "has more dims than numpy allows", fmt::format("at most {}", kMaxDims));
      }
      shape.push_back(parse_dim());
      skip_space();
      if (consume(',')) {
        skip_space();
        continue;
      }
      if (shape.size() == 1) fail_here("',' after a single dim (a 1-tuple is written (n,))");
      if (!at(')')) fail_here("',' or ')' in the shape tuple");
    }
    ++pos_;
    return shape;
  }

  std::string_view text_;
  const std::string& context_;
  std::size_t pos_ = 0;
};

}  // namespace

NpyHeader parse_npy_header(std::string_view text, const std::string& context) {
  return HeaderParser(text, context).parse();
}

}  // namespace sculptor::io::detail
