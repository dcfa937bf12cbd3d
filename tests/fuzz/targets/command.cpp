// Fuzz target: gmap::Command::parse (text and JSON forms). Properties: only
// gmap::invalid_argument escapes, and its message lists the accepted forms; an accepted command
// has an absolute target in [0, 1] or a delta in [−1, 1], and a part index ≥ −1.
#include <string>

#include "fuzz/fuzz_target.hpp"
#include "gmap/kinematics/command.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  gmap::Command c;
  try {
    c = gmap::Command::parse(text);
  } catch (const gmap::invalid_argument& e) {
    GMAP_FUZZ_CHECK(std::string(e.what()).find("accepted forms") != std::string::npos,
                    "the refusal does not list the accepted forms");
    return 0;
  }
  if (c.relative)
    GMAP_FUZZ_CHECK(c.value >= -1.0 && c.value <= 1.0, "delta outside [-1, 1]");
  else
    GMAP_FUZZ_CHECK(c.value >= 0.0 && c.value <= 1.0, "target outside [0, 1]");
  GMAP_FUZZ_CHECK(c.part.index >= -1, "part index");
  const double s = c.apply(0.5);
  GMAP_FUZZ_CHECK(s >= 0.0 && s <= 1.0, "apply outside [0, 1]");
  return 1;
}
