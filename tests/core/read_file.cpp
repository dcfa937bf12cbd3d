// Tests of gmap/core/read_file.hpp, the whole-file reader behind every parser's read_* function:
// exact bytes against a file written here, and each failure (missing file, folder, read error)
// as a gmap::runtime_error naming the function and the file, never an iostream exception.
#include "gmap/core/read_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "../error_check.hpp"

namespace fs = std::filesystem;

namespace {

fs::path scratch() {
  const fs::path d =
      fs::temp_directory_path() / ("gmap_test_read_file_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST(ReadFile, ReturnsEveryByteOfARegularFile) {
  const fs::path p = scratch() / "bytes.bin";
  std::mt19937 rng(7);
  for (std::size_t n : {std::size_t(0), std::size_t(1), std::size_t(4097), std::size_t(1) << 20}) {
    std::string want(n, '\0');
    for (auto& c : want) c = char(rng());  // NULs and bytes ≥ 0x80 included
    std::ofstream(p, std::ios::binary | std::ios::trunc).write(want.data(), std::streamsize(n));
    EXPECT_EQ(gmap::detail::read_file(p, "f"), want) << n;
    const auto v = gmap::detail::read_file<std::vector<std::uint8_t>>(p, "f");
    ASSERT_EQ(v.size(), n);
    EXPECT_TRUE(std::equal(v.begin(), v.end(), want.begin(),
                           [](std::uint8_t a, char b) { return a == std::uint8_t(b); }));
  }
}

TEST(ReadFile, ReadsFilesThatReportNoSize) {
  // /proc files are regular files of size 0 whose contents appear when read.
  const std::string s = gmap::detail::read_file("/proc/self/status", "f");
  EXPECT_EQ(s.rfind("Name:", 0), 0u) << s.substr(0, 40);
}

TEST(ReadFile, FailuresNameTheFunctionAndTheFile) {
  const fs::path dir = scratch();
  const fs::path missing = dir / "missing.txt";
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::detail::read_file(missing, "read_x"); },
                                                "read_x", "cannot open '" + missing.string() + "'");
  // A folder opens as a stream on Linux and then fails on the first read (an ios_base::failure
  // or an empty string before this reader): it is refused by name.
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::detail::read_file(dir, "read_x"); },
                                                "read_x", "is a folder, not a file");
  // /proc/self/mem opens, then reading at offset 0 (unmapped) fails with EIO.
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::detail::read_file("/proc/self/mem", "read_x"); }, "read_x",
      "reading '/proc/self/mem' failed (");
  fs::remove_all(dir);
}
