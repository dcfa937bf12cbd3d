// Fuzz target: gmap's built-in OBJ reader (gmap::scene::read_obj_minimal; tinyobjloader is not
// ours to fuzz). Properties: only gmap::runtime_error escapes; an accepted mesh has finite
// vertices and face indices inside the vertex list.
#include <cmath>

#include "fuzz/fuzz_target.hpp"
#include "gmap/scene/obj_loader.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::scene::TriangleMesh<double> m;
  try {
    m = gmap::scene::read_obj_minimal<double>(
        std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.obj");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  GMAP_FUZZ_CHECK(m.V.allFinite(), "non-finite vertex");
  if (m.F.size() > 0)
    GMAP_FUZZ_CHECK(m.F.minCoeff() >= 0 && m.F.maxCoeff() < m.V.rows(), "face index out of range");
  return 1;
}
