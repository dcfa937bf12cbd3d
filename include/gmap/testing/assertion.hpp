/// @file
/// Exception type the test suite maps GMAP_ASSERT onto (define GMAP_ASSERT before including gmap).
#pragma once

#include <stdexcept>

namespace gmap::testing {

/// Thrown by a GMAP_ASSERT redefined as in tests/CMakeLists.txt.
struct assertion_failure : std::logic_error {
  using std::logic_error::logic_error;
};

}  // namespace gmap::testing
