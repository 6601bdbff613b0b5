#pragma once
// Internal helpers shared by the readers: number parsing, a line/token cursor, byte loads.
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::io::detail {

inline bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/// The most values one record of a cloud file may have (text columns, PLY properties of an
/// element, PCD fields): far above any real file (x y z, normals, colour and a few attributes),
/// and a bound on the attributes a hostile header makes.
inline constexpr std::size_t kMaxRecordValues = 4096;

/// Attribute names made unique in the order given ("a", "a_", "a__", ...), in time linear in
/// their length: a name taken again resumes where the last one of that base stopped.
class UniqueNames {
 public:
  std::string take(const std::string& base) {
    std::size_t& tried = next_[base];
    std::string n = base + std::string(tried, '_');
    while (!used_.insert(n).second) n += '_', ++tried;
    ++tried;
    return n;
  }

 private:
  std::unordered_set<std::string> used_;
  std::unordered_map<std::string, std::size_t> next_;
};

/// Parses the whole token as a double ("nan"/"inf" accepted; a leading '+' accepted).
inline bool parse_double(std::string_view tok, double& out) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  if (tok.empty()) return false;
  auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), out);
  if (ec == std::errc::result_out_of_range) {
    // Denormal/huge: fall back to strtod semantics (inf or 0), still a number, if the whole
    // token is one.
    if (p != tok.data() + tok.size()) return false;
    std::string s(tok);
    out = std::strtod(s.c_str(), nullptr);
    return true;
  }
  return ec == std::errc() && p == tok.data() + tok.size();
}

inline bool parse_int64(std::string_view tok, std::int64_t& out) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  if (tok.empty()) return false;
  auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), out);
  return ec == std::errc() && p == tok.data() + tok.size();
}

inline bool parse_uint64(std::string_view tok, std::uint64_t& out) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  if (tok.empty()) return false;
  auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), out);
  return ec == std::errc() && p == tok.data() + tok.size();
}

/// A short, printable rendering of a token for error messages.
inline std::string quote(std::string_view tok) {
  std::string s = "'";
  for (std::size_t i = 0; i < tok.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(tok[i]);
    if (c >= 32 && c < 127) {
      s += static_cast<char>(c);
    } else {
      static const char* hex = "0123456789abcdef";
      s += "\\x";
      s += hex[c >> 4];
      s += hex[c & 15];
    }
  }
  if (tok.size() > 40) s += "...";
  return s + "'";
}

/// Splits a line into tokens at whitespace (and, when `commas`, at ',' and ';').
inline void split(std::string_view line, std::vector<std::string_view>& out, bool commas) {
  out.clear();
  std::size_t i = 0;
  const auto sep = [&](char c) { return is_space(c) || (commas && (c == ',' || c == ';')); };
  while (i < line.size()) {
    while (i < line.size() && sep(line[i])) ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    while (j < line.size() && !sep(line[j])) ++j;
    out.push_back(line.substr(i, j - i));
    i = j;
  }
}

/// Iterates over the lines of a buffer, counting them (1-based).
class LineReader {
 public:
  explicit LineReader(std::string_view data, std::size_t start = 0, std::uint64_t first_line = 1)
      : data_(data), pos_(start), next_line_(first_line) {}
  /// Next line without its terminator ("\n", "\r\n" or a lone "\r", as old Mac files end
  /// their lines); false at the end.
  bool next(std::string_view& line) {
    if (pos_ >= data_.size()) return false;
    std::size_t e = data_.find('\n', pos_);
    if (e == std::string_view::npos) e = data_.size();
    std::size_t end = e;
    if (const void* cr = std::memchr(data_.data() + pos_, '\r', e - pos_)) {
      const std::size_t r = static_cast<std::size_t>(static_cast<const char*>(cr) - data_.data());
      if (r + 1 < e)
        e = end = r;  // a lone CR ends the line
      else
        end = r;  // CR LF
    }
    line = data_.substr(pos_, end - pos_);
    pos_ = e + 1;
    line_ = next_line_++;
    return true;
  }
  std::uint64_t line() const { return line_; }
  std::size_t pos() const { return pos_; }

 private:
  std::string_view data_;
  std::size_t pos_;
  std::uint64_t next_line_;
  std::uint64_t line_ = 0;
};

/// Token cursor over ascii data that keeps the current line number.
class TokenCursor {
 public:
  TokenCursor(std::string_view data, std::size_t pos, std::uint64_t line, std::string_view source)
      : data_(data), pos_(pos), line_(line), source_(source) {}
  bool next(std::string_view& tok) {
    while (pos_ < data_.size()) {
      const char c = data_[pos_];
      if (c == '\n') {
        ++line_;
        ++pos_;
      } else if (is_space(c)) {
        ++pos_;
      } else {
        break;
      }
    }
    if (pos_ >= data_.size()) {
      if (tok_line_ > 0) line_ = tok_line_;  // report EOF at the last line with data
      return false;
    }
    tok_line_ = line_;
    const std::size_t b = pos_;
    while (pos_ < data_.size() && data_[pos_] != '\n' && !is_space(data_[pos_])) ++pos_;
    tok = data_.substr(b, pos_ - b);
    return true;
  }
  double number(std::string_view what) {
    std::string_view tok;
    if (!next(tok)) fail(std::string("unexpected end of file, expected ") + std::string(what));
    double v;
    if (!parse_double(tok, v))
      fail("expected a number (" + std::string(what) + "), found " + quote(tok));
    return v;
  }
  std::int64_t integer(std::string_view what) {
    std::string_view tok;
    if (!next(tok)) fail(std::string("unexpected end of file, expected ") + std::string(what));
    std::int64_t v;
    if (!parse_int64(tok, v)) {
      // Accept integral floats ("3.0"), as some writers emit them.
      double d;
      if (parse_double(tok, d) && d > -9.2e18 && d < 9.2e18 &&
          d == static_cast<double>(static_cast<std::int64_t>(d)))
        return static_cast<std::int64_t>(d);
      fail("expected an integer (" + std::string(what) + "), found " + quote(tok));
    }
    return v;
  }
  [[noreturn]] void fail(std::string_view what) const {
    throw_input_error({source_, line_, UINT64_MAX}, what);
  }
  std::uint64_t line() const { return line_; }
  std::size_t pos() const { return pos_; }

 private:
  std::string_view data_;
  std::size_t pos_;
  std::uint64_t line_;
  std::uint64_t tok_line_ = 0;
  std::string_view source_;
};

/// Loads a scalar of type `t` from `p` (unaligned), byte-swapping when `swap`.
inline double load_scalar(const char* p, ScalarType t, bool swap) {
  unsigned char b[8];
  const std::size_t n = size_of(t);
  std::memcpy(b, p, n);
  if (swap)
    for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
  switch (t) {
    case ScalarType::Int8: {
      std::int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case ScalarType::UInt8:
      return b[0];
    case ScalarType::Int16: {
      std::int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case ScalarType::UInt16: {
      std::uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case ScalarType::Int32: {
      std::int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ScalarType::UInt32: {
      std::uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ScalarType::Int64: {
      std::int64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case ScalarType::UInt64: {
      std::uint64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case ScalarType::Float32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ScalarType::Float64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0.0;
}

/// Calls body(i, v) for every i in [begin, end), v being the value of type `t` stored at
/// p + i * stride (unaligned, byte-swapped when `swap`) converted to double, as load_scalar
/// gives it. The type switch is outside the loop: the column decoders of the binary readers.
template <class Body>
inline void for_each_scalar(const char* p, std::size_t stride, ScalarType t, bool swap,
                            std::size_t begin, std::size_t end, Body&& body) {
  auto run = [&](auto tag) {
    using T = decltype(tag);
    for (std::size_t i = begin; i < end; ++i) {
      unsigned char b[sizeof(T)];
      std::memcpy(b, p + i * stride, sizeof(T));
      if (swap)
        for (std::size_t k = 0; k < sizeof(T) / 2; ++k) std::swap(b[k], b[sizeof(T) - 1 - k]);
      T v;
      std::memcpy(&v, b, sizeof(T));
      body(i, static_cast<double>(v));
    }
  };
  switch (t) {
    case ScalarType::Int8:
      run(std::int8_t{});
      break;
    case ScalarType::UInt8:
      run(std::uint8_t{});
      break;
    case ScalarType::Int16:
      run(std::int16_t{});
      break;
    case ScalarType::UInt16:
      run(std::uint16_t{});
      break;
    case ScalarType::Int32:
      run(std::int32_t{});
      break;
    case ScalarType::UInt32:
      run(std::uint32_t{});
      break;
    case ScalarType::Int64:
      run(std::int64_t{});
      break;
    case ScalarType::UInt64:
      run(std::uint64_t{});
      break;
    case ScalarType::Float32:
      run(float{});
      break;
    case ScalarType::Float64:
      run(double{});
      break;
  }
}

/// for_each_scalar into coordinate `axis` of a positions or normals array: v[i][axis] = value.
inline void decode_axis(const char* p, std::size_t stride, ScalarType t, bool swap,
                        std::size_t begin, std::size_t end, std::vector<Eigen::Vector3f>& v,
                        int axis) {
  for_each_scalar(p, stride, t, swap, begin, end,
                  [&](std::size_t i, double x) { v[i][axis] = static_cast<float>(x); });
}

/// The range of an integer type: its bounds and their text ("0 .. 255"); a float type has none
/// (any value). A text value outside it is an error, never clamped (uchar 300 used to read as
/// 255); the writers saturate to it (saturate_integer).
struct IntegerRange {
  double lo, hi;
  const char* text;
};
inline IntegerRange integer_range_of(ScalarType t) {
  switch (t) {
    case ScalarType::Int8:
      return {-128, 127, "-128 .. 127"};
    case ScalarType::UInt8:
      return {0, 255, "0 .. 255"};
    case ScalarType::Int16:
      return {-32768, 32767, "-32768 .. 32767"};
    case ScalarType::UInt16:
      return {0, 65535, "0 .. 65535"};
    case ScalarType::Int32:
      return {-2147483648.0, 2147483647.0, "-2147483648 .. 2147483647"};
    case ScalarType::UInt32:
      return {0, 4294967295.0, "0 .. 4294967295"};
    case ScalarType::Int64:
      return {-9223372036854775808.0, 9223372036854775807.0,
              "-9223372036854775808 .. 9223372036854775807"};
    case ScalarType::UInt64:
      return {0, 18446744073709551615.0, "0 .. 18446744073709551615"};
    default:
      return {-HUGE_VAL, HUGE_VAL, ""};
  }
}
inline std::string integer_range(ScalarType t) {
  return integer_range_of(t).text;
}
/// Whether `v` fits type t (NaN fits only a float type).
inline bool fits(double v, ScalarType t) {
  const IntegerRange r = integer_range_of(t);
  return (v >= r.lo && v <= r.hi) || t == ScalarType::Float32 || t == ScalarType::Float64;
}

/// Rounds a value parsed from text to what a field of type t holds (float32 fields: to float).
inline double quantize(double v, ScalarType t) {
  return t == ScalarType::Float32 ? static_cast<double>(static_cast<float>(v)) : v;
}

/// Stores `v` converted to type `t` (saturating for integers; NaN as 0) at `b`, size_of(t) bytes.
inline void store_scalar_to(unsigned char* b, double v, ScalarType t, bool swap) {
  const std::size_t n = size_of(t);
  auto sat = [&](double lo, double hi) {
    if (!(v == v)) return 0.0;
    return v < lo ? lo : (v > hi ? hi : v);
  };
  switch (t) {
    case ScalarType::Int8: {
      auto x = static_cast<std::int8_t>(sat(-128, 127));
      std::memcpy(b, &x, 1);
      break;
    }
    case ScalarType::UInt8: {
      auto x = static_cast<std::uint8_t>(sat(0, 255));
      std::memcpy(b, &x, 1);
      break;
    }
    case ScalarType::Int16: {
      auto x = static_cast<std::int16_t>(sat(-32768, 32767));
      std::memcpy(b, &x, 2);
      break;
    }
    case ScalarType::UInt16: {
      auto x = static_cast<std::uint16_t>(sat(0, 65535));
      std::memcpy(b, &x, 2);
      break;
    }
    case ScalarType::Int32: {
      auto x = static_cast<std::int32_t>(sat(-2147483648.0, 2147483647.0));
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::UInt32: {
      auto x = static_cast<std::uint32_t>(sat(0, 4294967295.0));
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::Int64: {
      auto x = static_cast<std::int64_t>(sat(-9.2e18, 9.2e18));
      std::memcpy(b, &x, 8);
      break;
    }
    case ScalarType::UInt64: {
      auto x = static_cast<std::uint64_t>(sat(0, 1.8e19));
      std::memcpy(b, &x, 8);
      break;
    }
    case ScalarType::Float32: {
      auto x = static_cast<float>(v);
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::Float64:
      std::memcpy(b, &v, 8);
      break;
  }
  if (swap)
    for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
}

/// Appends `v` converted to type `t` (saturating for integers) to `out`.
inline void store_scalar(std::string& out, double v, ScalarType t, bool swap) {
  unsigned char b[8];
  store_scalar_to(b, v, t, swap);
  out.append(reinterpret_cast<const char*>(b), size_of(t));
}

/// Shortest text that reads back to the same value of type t.
/// An integer value written as text: saturated to type t's range (NaN as 0), as the binary
/// writers store it (store_scalar_to), so that the readers, which refuse a value outside its
/// type, read back what a binary file holds. 64-bit types stop at 9.2e18 / 1.8e19, which their
/// casts hold.
inline double saturate_integer(double v, ScalarType t) {
  const IntegerRange r = integer_range_of(t);
  const double lo = std::max(r.lo, -9.2e18);
  const double hi = std::min(r.hi, t == ScalarType::Int64 ? 9.2e18 : 1.8e19);
  return !(v == v) ? 0.0 : std::clamp(v, lo, hi);
}

inline void append_number(std::string& out, double v, ScalarType t) {
  char buf[64];
  std::to_chars_result r;
  if (t == ScalarType::Float32) {
    r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
  } else if (t == ScalarType::Float64) {
    r = std::to_chars(buf, buf + sizeof buf, v);
  } else {
    v = saturate_integer(v, t);
    if (t == ScalarType::UInt64 || t == ScalarType::UInt32 || t == ScalarType::UInt16 ||
        t == ScalarType::UInt8)
      r = std::to_chars(buf, buf + sizeof buf, static_cast<std::uint64_t>(v));
    else
      r = std::to_chars(buf, buf + sizeof buf, static_cast<std::int64_t>(v));
  }
  out.append(buf, r.ptr);
}

inline void append_float(std::string& out, float v) {
  append_number(out, v, ScalarType::Float32);
}

inline std::string lower(std::string_view s) {
  std::string r(s);
  for (auto& c : r) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  return r;
}

}  // namespace slampost::io::detail
