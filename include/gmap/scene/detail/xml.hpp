/// @file
/// A small, strict XML reader for URDF files: elements, attributes (with the five predefined
/// entities and numeric character references), comments, the prolog, DOCTYPE and CDATA. Text
/// content is kept per element (URDF does not need it). Not a validating parser.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"

namespace gmap::detail {

/// One XML element: its tag, attributes in document order, child elements and text.
struct XmlElement {
  std::string name;
  std::vector<std::pair<std::string, std::string>> attributes;
  std::vector<XmlElement> children;
  std::string text;  ///< concatenated character data directly inside the element
  int line = 0;      ///< line of the start tag (1-based), for error messages

  /// The value of attribute `key`, or nullptr.
  const std::string* attribute(std::string_view key) const {
    for (const auto& a : attributes)
      if (a.first == key) return &a.second;
    return nullptr;
  }
  /// The first child element called `tag`, or nullptr.
  const XmlElement* child(std::string_view tag) const {
    for (const auto& c : children)
      if (c.name == tag) return &c;
    return nullptr;
  }
};

/// Recursive-descent reader over a string; `source` names the file in error messages.
class XmlReader {
 public:
  XmlReader(std::string_view text, std::string source) : s_(text), source_(std::move(source)) {}

  /// Parses the whole document and returns its root element.
  /// @throws gmap::runtime_error "[gmap] parse_xml: <source>:<line>: what; ..." on malformed XML.
  XmlElement parse() {
    skip_misc();
    if (eof() || peek() != '<') fail("expected the root element");
    XmlElement root = element(0);
    skip_misc();
    if (!eof()) fail("content after the root element </" + root.name + ">");
    return root;
  }

 private:
  std::string_view s_;
  std::string source_;
  std::size_t i_ = 0;
  int line_ = 1;

  [[noreturn]] void fail(const std::string& what) const {
    raise<runtime_error>("parse_xml", source_, ":", line_, ": ", what,
                         "; the file is not well-formed XML");
  }
  bool eof() const { return i_ >= s_.size(); }
  char peek() const { return s_[i_]; }
  bool starts_with(std::string_view p) const { return s_.substr(i_, p.size()) == p; }
  void advance(std::size_t n = 1) {
    for (std::size_t k = 0; k < n && i_ < s_.size(); ++k, ++i_)
      if (s_[i_] == '\n') ++line_;
  }
  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
  static bool is_name_char(char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == ':' || c == '-' || c == '.' || static_cast<unsigned char>(c) >= 0x80;
  }
  void skip_space() {
    while (!eof() && is_space(peek())) advance();
  }
  void skip_until(std::string_view end, const char* what) {
    const std::size_t at = s_.find(end, i_);
    if (at == std::string_view::npos) fail(std::string("unterminated ") + what);
    advance(at + end.size() - i_);
  }
  // Whitespace, comments, processing instructions and DOCTYPE between markup.
  void skip_misc() {
    for (;;) {
      skip_space();
      if (starts_with("<!--")) {
        skip_until("-->", "comment");
      } else if (starts_with("<?")) {
        skip_until("?>", "processing instruction");
      } else if (starts_with("<!DOCTYPE")) {
        skip_doctype();
      } else {
        return;
      }
    }
  }
  void skip_doctype() {
    int depth = 0;
    while (!eof()) {
      const char c = peek();
      advance();
      if (c == '[') ++depth;
      if (c == ']') --depth;
      if (c == '>' && depth <= 0) return;
    }
    fail("unterminated DOCTYPE");
  }
  std::string name() {
    const std::size_t b = i_;
    while (!eof() && is_name_char(peek())) advance();
    if (i_ == b) fail("expected a name");
    return std::string(s_.substr(b, i_ - b));
  }
  static void append_utf8(std::string& out, std::uint32_t cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (cp >> 18));
      out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }
  // Decodes an entity starting at '&'; appends it to out.
  void entity(std::string& out) {
    const std::size_t semi = s_.find(';', i_);
    if (semi == std::string_view::npos || semi - i_ > 12) fail("unterminated entity reference");
    const std::string_view e = s_.substr(i_ + 1, semi - i_ - 1);
    if (e == "lt") {
      out += '<';
    } else if (e == "gt") {
      out += '>';
    } else if (e == "amp") {
      out += '&';
    } else if (e == "quot") {
      out += '"';
    } else if (e == "apos") {
      out += '\'';
    } else if (e.size() >= 2 && e[0] == '#') {
      const bool hex = e[1] == 'x' || e[1] == 'X';
      const std::string_view digits = e.substr(hex ? 2 : 1);
      if (digits.empty()) fail("empty character reference");
      std::uint32_t cp = 0;
      for (char c : digits) {
        int d = -1;
        if (c >= '0' && c <= '9') d = c - '0';
        if (hex && c >= 'a' && c <= 'f') d = c - 'a' + 10;
        if (hex && c >= 'A' && c <= 'F') d = c - 'A' + 10;
        if (d < 0 || cp > 0x10FFFF) fail("bad character reference &" + std::string(e) + ";");
        cp = cp * (hex ? 16 : 10) + static_cast<std::uint32_t>(d);
      }
      if (cp == 0 || cp > 0x10FFFF) fail("bad character reference &" + std::string(e) + ";");
      append_utf8(out, cp);
    } else {
      fail("unknown entity &" + std::string(e) + ";");
    }
    advance(semi + 1 - i_);
  }
  std::string attribute_value() {
    if (eof() || (peek() != '"' && peek() != '\'')) fail("expected a quoted attribute value");
    const char q = peek();
    advance();
    std::string v;
    while (!eof() && peek() != q) {
      if (peek() == '<') fail("'<' inside an attribute value");
      if (peek() == '&') {
        entity(v);
      } else {
        v += peek();
        advance();
      }
    }
    if (eof()) fail("unterminated attribute value");
    advance();
    return v;
  }
  XmlElement element(int depth) {
    if (depth > 256) fail("elements nested deeper than 256");
    XmlElement el;
    el.line = line_;
    advance();  // '<'
    el.name = name();
    for (;;) {
      const bool had_space = !eof() && is_space(peek());
      skip_space();
      if (eof()) fail("unterminated start tag <" + el.name);
      if (starts_with("/>")) {
        advance(2);
        return el;
      }
      if (peek() == '>') {
        advance();
        break;
      }
      if (!had_space) fail("expected whitespace between attributes in <" + el.name + ">");
      std::string key = name();
      skip_space();
      if (eof() || peek() != '=') fail("expected '=' after attribute " + key);
      advance();
      skip_space();
      std::string value = attribute_value();
      if (el.attribute(key)) fail("attribute " + key + " repeated in <" + el.name + ">");
      el.attributes.emplace_back(std::move(key), std::move(value));
    }
    // Content.
    for (;;) {
      if (eof()) fail("element <" + el.name + "> is not closed");
      if (starts_with("</")) {
        advance(2);
        const std::string end = name();
        if (end != el.name) fail("</" + end + "> closes <" + el.name + ">");
        skip_space();
        if (eof() || peek() != '>') fail("expected '>' after </" + end);
        advance();
        return el;
      }
      if (starts_with("<!--")) {
        skip_until("-->", "comment");
      } else if (starts_with("<![CDATA[")) {
        advance(9);
        const std::size_t at = s_.find("]]>", i_);
        if (at == std::string_view::npos) fail("unterminated CDATA section");
        el.text += std::string(s_.substr(i_, at - i_));
        advance(at + 3 - i_);
      } else if (starts_with("<?")) {
        skip_until("?>", "processing instruction");
      } else if (peek() == '<') {
        el.children.push_back(element(depth + 1));
      } else if (peek() == '&') {
        entity(el.text);
      } else {
        el.text += peek();
        advance();
      }
    }
  }
};

/// Parses an XML document. @throws gmap::runtime_error naming `source` and the line.
inline XmlElement parse_xml(std::string_view text, const std::string& source) {
  return XmlReader(text, source).parse();
}

}  // namespace gmap::detail
