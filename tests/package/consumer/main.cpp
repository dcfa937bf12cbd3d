// Uses the core headers only; exits non-zero if anything is off.
#include <cstdio>
#include <gmap/core/error.hpp>
#include <gmap/core/tolerance.hpp>
#include <gmap/version.hpp>

int main() {
  try {
    gmap::detail::raise<gmap::invalid_argument>("consumer", "expected");
  } catch (const gmap::invalid_argument& e) {
    std::printf("gmap %s consumer ok: %s\n", GMAP_VERSION_STRING, e.what());
    return gmap::tol<double>::eps_12() > 0 ? 0 : 1;
  }
  return 1;
}
