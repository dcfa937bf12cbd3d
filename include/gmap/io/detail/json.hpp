/// @file
/// A small, strict JSON (RFC 8259) reader and string escaper, enough for safetensors headers,
/// dataset joint_params.json files and the JSON form of gmap::Command. Kept in gmap so that the
/// core io headers depend on the standard library only; it is not a general-purpose JSON library
/// (no pretty-printing, numbers are kept as their source text; as_u64/as_double convert them).
#pragma once

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace gmap::detail::json {

/// Thrown by parse() on malformed input; `what()` says what and `offset` where (byte index).
class parse_error : public std::runtime_error {
 public:
  parse_error(const std::string& what, std::size_t at)
      : std::runtime_error(what + " at byte " + std::to_string(at)), offset(at) {}
  std::size_t offset;  ///< byte offset in the parsed text
};

struct Member;

/// One JSON value. Objects keep their members in source order, duplicates included, so that
/// callers can reject duplicate keys with a precise message.
struct Value {
  enum class Kind { Null, Bool, Number, String, Array, Object };
  Kind kind = Kind::Null;
  bool boolean = false;
  std::string text;  ///< String: the decoded UTF-8 string; Number: the number's source text
  std::vector<Value> array;
  std::vector<Member> object;  ///< Object: key/value pairs in source order

  bool is_object() const { return kind == Kind::Object; }
  bool is_array() const { return kind == Kind::Array; }
  bool is_string() const { return kind == Kind::String; }
  bool is_number() const { return kind == Kind::Number; }
  bool is_bool() const { return kind == Kind::Bool; }
  bool is_null() const { return kind == Kind::Null; }

  /// The number as a non-negative integer if it is written as one (no sign, fraction or
  /// exponent) and fits in 64 bits; false otherwise.
  bool as_u64(std::uint64_t& out) const {
    if (kind != Kind::Number || text.empty()) return false;
    for (char c : text)
      if (c < '0' || c > '9') return false;
    auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
    return ec == std::errc() && ptr == text.data() + text.size();
  }

  /// The number as the nearest double (locale-independent); false if this is not a number or its
  /// magnitude is out of double's range (overflows to infinity or underflows to zero).
  bool as_double(double& out) const {
    if (kind != Kind::Number || text.empty()) return false;
    auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
    return ec == std::errc() && ptr == text.data() + text.size();
  }

  /// True when the number is written without a fraction or an exponent ("-3", not "3.0"/"3e0").
  bool is_integer_literal() const {
    return kind == Kind::Number && text.find_first_of(".eE") == std::string::npos;
  }

  /// The first member named `key`, or nullptr (objects only).
  inline const Value* find(std::string_view key) const;
};

/// One member of a JSON object.
struct Member {
  std::string key;
  Value value;
};

inline const Value* Value::find(std::string_view key) const {
  for (const auto& [k, v] : object)
    if (k == key) return &v;
  return nullptr;
}

namespace impl {

/// Maximum nesting of arrays/objects; deeper input is rejected instead of overflowing the stack.
inline constexpr int max_depth = 64;

class Parser {
 public:
  explicit Parser(std::string_view s) : s_(s) {}

  Value document() {
    skip_ws();
    Value v = value(0);
    skip_ws();
    if (i_ != s_.size()) fail("unexpected trailing characters");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw parse_error(what, i_); }

  void skip_ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r'))
      ++i_;
  }

  char peek() const {
    if (i_ >= s_.size()) fail("unexpected end of input");
    return s_[i_];
  }

  void expect_word(std::string_view w) {
    if (s_.substr(i_, w.size()) != w) fail("invalid literal");
    i_ += w.size();
  }

  Value value(int depth) {
    if (depth > max_depth) fail("nesting deeper than 64 levels");
    Value v;
    switch (peek()) {
      case '{':
        v.kind = Value::Kind::Object;
        ++i_;
        skip_ws();
        if (peek() == '}') {
          ++i_;
          return v;
        }
        for (;;) {
          skip_ws();
          if (peek() != '"') fail("expected a string key");
          std::string key = string();
          skip_ws();
          if (peek() != ':') fail("expected ':'");
          ++i_;
          skip_ws();
          v.object.push_back(Member{std::move(key), value(depth + 1)});
          skip_ws();
          char c = peek();
          ++i_;
          if (c == '}') return v;
          if (c != ',') fail("expected ',' or '}'");
        }
      case '[':
        v.kind = Value::Kind::Array;
        ++i_;
        skip_ws();
        if (peek() == ']') {
          ++i_;
          return v;
        }
        for (;;) {
          skip_ws();
          v.array.push_back(value(depth + 1));
          skip_ws();
          char c = peek();
          ++i_;
          if (c == ']') return v;
          if (c != ',') fail("expected ',' or ']'");
        }
      case '"':
        v.kind = Value::Kind::String;
        v.text = string();
        return v;
      case 't':
        expect_word("true");
        v.kind = Value::Kind::Bool;
        v.boolean = true;
        return v;
      case 'f':
        expect_word("false");
        v.kind = Value::Kind::Bool;
        return v;
      case 'n':
        expect_word("null");
        return v;
      default:
        v.kind = Value::Kind::Number;
        v.text = number();
        return v;
    }
  }

  static bool digit(char c) { return c >= '0' && c <= '9'; }

  // number = [ minus ] int [ frac ] [ exp ]; int = zero / ( digit1-9 *DIGIT )
  std::string number() {
    std::size_t start = i_;
    if (i_ < s_.size() && s_[i_] == '-') ++i_;
    if (i_ >= s_.size() || !digit(s_[i_])) fail("invalid value");
    if (s_[i_] == '0')
      ++i_;
    else
      while (i_ < s_.size() && digit(s_[i_])) ++i_;
    if (i_ < s_.size() && s_[i_] == '.') {
      ++i_;
      if (i_ >= s_.size() || !digit(s_[i_])) fail("invalid number: digit expected after '.'");
      while (i_ < s_.size() && digit(s_[i_])) ++i_;
    }
    if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
      ++i_;
      if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) ++i_;
      if (i_ >= s_.size() || !digit(s_[i_])) fail("invalid number: digit expected in exponent");
      while (i_ < s_.size() && digit(s_[i_])) ++i_;
    }
    return std::string(s_.substr(start, i_ - start));
  }

  unsigned hex4() {
    if (s_.size() - i_ < 4) fail("truncated \\u escape");
    unsigned u = 0;
    for (int k = 0; k < 4; ++k) {
      char c = s_[i_++];
      u <<= 4;
      if (c >= '0' && c <= '9')
        u |= unsigned(c - '0');
      else if (c >= 'a' && c <= 'f')
        u |= unsigned(c - 'a' + 10);
      else if (c >= 'A' && c <= 'F')
        u |= unsigned(c - 'A' + 10);
      else
        fail("invalid hex digit in \\u escape");
    }
    return u;
  }

  static void append_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out += char(cp);
    } else if (cp < 0x800) {
      out += char(0xC0 | (cp >> 6));
      out += char(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += char(0xE0 | (cp >> 12));
      out += char(0x80 | ((cp >> 6) & 0x3F));
      out += char(0x80 | (cp & 0x3F));
    } else {
      out += char(0xF0 | (cp >> 18));
      out += char(0x80 | ((cp >> 12) & 0x3F));
      out += char(0x80 | ((cp >> 6) & 0x3F));
      out += char(0x80 | (cp & 0x3F));
    }
  }

  // Validates one UTF-8 sequence starting at i_ (RFC 3629: no overlongs, no surrogates,
  // at most U+10FFFF) and appends it.
  void utf8_sequence(std::string& out) {
    const auto b0 = static_cast<unsigned char>(s_[i_]);
    int len = 0;
    unsigned cp = 0, min = 0;
    if (b0 >= 0xC2 && b0 <= 0xDF)
      len = 2, cp = b0 & 0x1F, min = 0x80;
    else if (b0 >= 0xE0 && b0 <= 0xEF)
      len = 3, cp = b0 & 0x0F, min = 0x800;
    else if (b0 >= 0xF0 && b0 <= 0xF4)
      len = 4, cp = b0 & 0x07, min = 0x10000;
    else
      fail("invalid UTF-8 lead byte");
    if (s_.size() - i_ < std::size_t(len)) fail("truncated UTF-8 sequence");
    for (int k = 1; k < len; ++k) {
      const auto b = static_cast<unsigned char>(s_[i_ + std::size_t(k)]);
      if ((b & 0xC0) != 0x80) fail("invalid UTF-8 continuation byte");
      cp = (cp << 6) | (b & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
      fail("invalid UTF-8 code point");
    out.append(s_.substr(i_, std::size_t(len)));
    i_ += std::size_t(len);
  }

  std::string string() {
    ++i_;  // opening quote
    std::string out;
    for (;;) {
      char c = peek();
      if (c == '"') {
        ++i_;
        return out;
      }
      if (static_cast<unsigned char>(c) < 0x20) fail("unescaped control character in string");
      if (static_cast<unsigned char>(c) >= 0x80) {
        utf8_sequence(out);
        continue;
      }
      ++i_;
      if (c != '\\') {
        out += c;
        continue;
      }
      char e = peek();
      ++i_;
      switch (e) {
        case '"':
          out += '"';
          break;
        case '\\':
          out += '\\';
          break;
        case '/':
          out += '/';
          break;
        case 'b':
          out += '\b';
          break;
        case 'f':
          out += '\f';
          break;
        case 'n':
          out += '\n';
          break;
        case 'r':
          out += '\r';
          break;
        case 't':
          out += '\t';
          break;
        case 'u': {
          unsigned cp = hex4();
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (s_.substr(i_, 2) != "\\u") fail("unpaired UTF-16 high surrogate");
            i_ += 2;
            unsigned lo = hex4();
            if (lo < 0xDC00 || lo > 0xDFFF) fail("invalid UTF-16 low surrogate");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
            fail("unpaired UTF-16 low surrogate");
          }
          append_utf8(out, cp);
          break;
        }
        default:
          fail("invalid escape sequence");
      }
    }
  }

  std::string_view s_;
  std::size_t i_ = 0;
};

}  // namespace impl

/// Parses one JSON document (surrounding whitespace allowed, nothing else after it).
/// @throws parse_error on malformed input (including invalid UTF-8 and nesting deeper than 64).
inline Value parse(std::string_view text) { return impl::Parser(text).document(); }

/// `s` as a JSON string literal, quotes included. `s` must be valid UTF-8 (passed through);
/// '"', '\\' and control characters are escaped.
inline std::string quote(std::string_view s) {
  static constexpr char hex[] = "0123456789abcdef";
  std::string out;
  out.reserve(s.size() + 2);
  out += '"';
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"')
      out += "\\\"";
    else if (c == '\\')
      out += "\\\\";
    else if (c == '\n')
      out += "\\n";
    else if (c == '\t')
      out += "\\t";
    else if (c == '\r')
      out += "\\r";
    else if (u < 0x20) {
      out += "\\u00";
      out += hex[u >> 4];
      out += hex[u & 15];
    } else
      out += c;
  }
  out += '"';
  return out;
}

/// True when `s` is valid UTF-8 (what quote() requires of its input).
inline bool valid_utf8(std::string_view s) {
  try {
    std::string q = "\"";
    for (char c : s)
      if (static_cast<unsigned char>(c) >= 0x20 && c != '"' && c != '\\') q += c;
    q += '"';
    parse(q);
    return true;
  } catch (const parse_error&) {
    return false;
  }
}

}  // namespace gmap::detail::json
