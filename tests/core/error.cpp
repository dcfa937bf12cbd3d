#include "gmap/core/error.hpp"

#include <gtest/gtest.h>

#include <string>

TEST(Error, RaiseFormatsFunctionAndPieces) {
  try {
    gmap::detail::raise<gmap::invalid_argument>("knn", "K = ", 5, " > #P = ", 3, "; lower K");
    FAIL() << "raise returned";
  } catch (const gmap::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "[gmap] knn: K = 5 > #P = 3; lower K");
  }
}

TEST(Error, TypesDeriveFromStd) {
  EXPECT_THROW(gmap::detail::raise<gmap::runtime_error>("f", "x"), std::runtime_error);
  EXPECT_THROW(gmap::detail::raise<gmap::invalid_argument>("f", "x"), std::invalid_argument);
}

TEST(Error, AssertThrowsInTests) {
  EXPECT_THROW(GMAP_ASSERT(1 == 2, "must fail"), gmap::testing::assertion_failure);
  EXPECT_NO_THROW(GMAP_ASSERT(1 == 1, "must pass"));
}
