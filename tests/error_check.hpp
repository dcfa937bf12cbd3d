// Shared by the tests: a gmap error must be thrown, of the right type, with a message that starts
// "[gmap] <function>:" and contains the expected words (the house rule for error messages).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "gmap/core/error.hpp"

namespace gmap::test {

/// Runs `f` and expects an `Error` whose message starts with "[gmap] <fn>:" and contains `part`.
template <class Error = invalid_argument, class F>
void expect_error(F&& f, const std::string& fn, const std::string& part) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one from " << fn << " mentioning '" << part << "'";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("[gmap] " + fn + ":", 0), 0u) << m;
    EXPECT_NE(m.find(part), std::string::npos) << m;
  }
}

}  // namespace gmap::test
