// Fuzz target: the strict JSON reader (gmap/io/detail/json.hpp). Properties: only
// json::parse_error escapes (with an offset inside the input); an accepted document, written
// back compactly (numbers as their source text, strings through json::quote), parses to the
// same value.
#include <string>

#include "fuzz/fuzz_target.hpp"
#include "gmap/io/detail/json.hpp"

namespace json = gmap::detail::json;

namespace {

void write(const json::Value& v, std::string& out) {
  using K = json::Value::Kind;
  switch (v.kind) {
    case K::Null:
      out += "null";
      break;
    case K::Bool:
      out += v.boolean ? "true" : "false";
      break;
    case K::Number:
      out += v.text;
      break;
    case K::String:
      out += json::quote(v.text);
      break;
    case K::Array:
      out += '[';
      for (std::size_t i = 0; i < v.array.size(); ++i) {
        if (i) out += ',';
        write(v.array[i], out);
      }
      out += ']';
      break;
    case K::Object:
      out += '{';
      for (std::size_t i = 0; i < v.object.size(); ++i) {
        if (i) out += ',';
        out += json::quote(v.object[i].key);
        out += ':';
        write(v.object[i].value, out);
      }
      out += '}';
      break;
  }
}

bool same(const json::Value& a, const json::Value& b) {
  if (a.kind != b.kind || a.boolean != b.boolean || a.text != b.text ||
      a.array.size() != b.array.size() || a.object.size() != b.object.size())
    return false;
  for (std::size_t i = 0; i < a.array.size(); ++i)
    if (!same(a.array[i], b.array[i])) return false;
  for (std::size_t i = 0; i < a.object.size(); ++i)
    if (a.object[i].key != b.object[i].key || !same(a.object[i].value, b.object[i].value))
      return false;
  return true;
}

}  // namespace

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  json::Value v;
  try {
    v = json::parse(text);
  } catch (const json::parse_error& e) {
    GMAP_FUZZ_CHECK(e.offset <= size, "error offset beyond the input");
    return 0;
  }
  std::string again;
  write(v, again);
  GMAP_FUZZ_CHECK(same(v, json::parse(again)), "compact round trip changed the value");
  return 1;
}
