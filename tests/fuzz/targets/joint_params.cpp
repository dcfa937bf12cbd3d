// Fuzz target: a dataset sample's joint_params.json (gmap::io::parse_joint_params). Properties:
// only gmap::runtime_error escapes; an accepted record has image sizes in [1, 65536], part labels
// ≥ 1, and survives joint_params_json → parse_joint_params with the same parts.
#include "fuzz/fuzz_target.hpp"
#include "gmap/io/dataset.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::io::SampleRecord r;
  try {
    gmap::io::parse_joint_params(std::string_view(reinterpret_cast<const char*>(data), size), r,
                                 "fuzz.json");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  GMAP_FUZZ_CHECK(r.camera.width >= 1 && r.camera.width <= 65536, "width");
  GMAP_FUZZ_CHECK(r.camera.height >= 1 && r.camera.height <= 65536, "height");
  GMAP_FUZZ_CHECK(r.valid_pixels >= 0, "valid_pixels");
  for (const auto& p : r.parts) GMAP_FUZZ_CHECK(p.label >= 1, "label");
  gmap::io::SampleRecord again;
  gmap::io::parse_joint_params(gmap::io::joint_params_json(r), again, "again.json");
  GMAP_FUZZ_CHECK(again.parts.size() == r.parts.size(), "part count changed");
  for (std::size_t k = 0; k < r.parts.size(); ++k) {
    GMAP_FUZZ_CHECK(again.parts[k].label == r.parts[k].label, "label changed");
    GMAP_FUZZ_CHECK(again.parts[k].type == r.parts[k].type, "type changed");
    GMAP_FUZZ_CHECK(again.parts[k].semantic == r.parts[k].semantic, "semantic changed");
  }
  GMAP_FUZZ_CHECK(again.camera.width == r.camera.width && again.instance == r.instance,
                  "camera or instance changed");
  return 1;
}
