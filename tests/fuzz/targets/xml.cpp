// Fuzz target: gmap's XML reader (gmap/scene/detail/xml.hpp), under URDF loading. Properties:
// only gmap::runtime_error escapes; an accepted document has a named root and element lines ≥ 1.
#include "gmap/scene/detail/xml.hpp"
#include "fuzz/fuzz_target.hpp"

namespace {
bool lines_ok(const gmap::detail::XmlElement& e, int depth) {
  if (e.name.empty() || e.line < 1 || depth > 100000) return false;
  for (const auto& c : e.children)
    if (!lines_ok(c, depth + 1)) return false;
  return true;
}
}  // namespace

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::detail::XmlElement root;
  try {
    root = gmap::detail::parse_xml(std::string_view(reinterpret_cast<const char*>(data), size),
                                   "fuzz.xml");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  GMAP_FUZZ_CHECK(lines_ok(root, 0), "unnamed element or bad line");
  return 1;
}
