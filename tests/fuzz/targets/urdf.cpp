// Fuzz target: gmap::scene::parse_urdf. Properties: only gmap::runtime_error escapes; an
// accepted model has at least one link, joints whose parent and child are valid, distinct links,
// unit finite axes for moving joints and lower ≤ upper.
#include <cmath>

#include "fuzz/fuzz_target.hpp"
#include "gmap/scene/urdf_loader.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::scene::UrdfModel<double> m;
  try {
    m = gmap::scene::parse_urdf<double>(std::string_view(reinterpret_cast<const char*>(data), size),
                                        "fuzz/robot.urdf");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  const auto& o = m.object;
  GMAP_FUZZ_CHECK(!o.links.empty(), "no links");
  const int n = int(o.links.size());
  for (const auto& j : o.joints) {
    GMAP_FUZZ_CHECK(
        j.parent >= 0 && j.parent < n && j.child >= 0 && j.child < n && j.parent != j.child,
        "joint links");
    if (j.type != gmap::scene::ArticulationType::fixed) {
      GMAP_FUZZ_CHECK(std::abs(j.axis.norm() - 1.0) < 1e-9, "axis not unit");
      GMAP_FUZZ_CHECK(j.lower <= j.upper, "lower > upper");
    }
  }
  for (const auto& v : m.visuals) GMAP_FUZZ_CHECK(v.link >= 0 && v.link < n, "visual link");
  return 1;
}
