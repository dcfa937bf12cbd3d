// Tests of gmap/io/pcd.hpp: hand-written ascii, binary and binary_compressed files (headers,
// records and LZF streams built here from the format's definition, independently of the reader)
// as the oracle, organized clouds with NaN points, round trips through write_pcd in float and
// double, and every error path.
#include "gmap/io/pcd.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"

namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gmap_test_pcd_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

template <class T>
void put(std::string& s, T v) {  // little-endian, like the format (the test host is too)
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

// An LZF stream of literal runs only (control byte n - 1 < 32, then n bytes): valid LZF that any
// decoder must expand to `raw`.
std::string lzf_literals(const std::string& raw) {
  std::string out;
  for (std::size_t i = 0; i < raw.size(); i += 32) {
    const std::size_t n = std::min<std::size_t>(32, raw.size() - i);
    out += char(n - 1);
    out += raw.substr(i, n);
  }
  return out;
}

template <class Scalar>
struct PcdTyped : ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PcdTyped, Scalars);

const char* kHead =
    "# .PCD v0.7 - Point Cloud Data file format\n"
    "VERSION 0.7\n";

}  // namespace

TEST(Pcd, ReadsAHandWrittenAsciiFileWithPackedColoursAndExtraFields) {
  // rgb as PCL writes it in ascii: the float whose bits are 0x00RRGGBB. 0x00FF8000 (255, 128, 0)
  // is the float 2.34184e-38; write it with enough digits to round-trip.
  const float orange = std::bit_cast<float>(std::uint32_t(0x00FF8000));
  char o[64];
  std::snprintf(o, sizeof o, "%.9g", double(orange));
  const std::string text = std::string(kHead) +
                           "FIELDS x y z intensity rgb\nSIZE 4 4 4 2 4\nTYPE F F F U F\n"
                           "COUNT 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 1 2 3 1 0 0 0\n"
                           "POINTS 3\nDATA ascii\n"
                           "0.5 -1.25 2 7 " +
                           o + "\n1e-3 +4 -0 65535 " + o + "\r\n\n  3 2 1 0 " + o + "\n";
  const auto c = gmap::io::parse_pcd<double>(text, "a.pcd");
  ASSERT_EQ(c.points.rows(), 3);
  EXPECT_EQ(c.points(0, 0), 0.5);
  EXPECT_EQ(c.points(0, 1), -1.25);
  EXPECT_EQ(c.points(1, 0), 1e-3);
  EXPECT_EQ(c.points(1, 1), 4.0);
  EXPECT_EQ(c.points(2, 2), 1.0);
  ASSERT_TRUE(c.has_colors());
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(int(c.colors(i, 0)), 255);
    EXPECT_EQ(int(c.colors(i, 1)), 128);
    EXPECT_EQ(int(c.colors(i, 2)), 0);
  }
  EXPECT_EQ(c.width, 3);
  EXPECT_EQ(c.height, 1);
  EXPECT_EQ(c.viewpoint(0), 1.0);
  EXPECT_EQ(c.viewpoint(3), 1.0);
}

TEST(Pcd, ReadsAHandBuiltBinaryFileOfMixedTypes) {
  // Record: x F8, normal COUNT 3 F4 (skipped), y F4, z I2, rgba U4 = 8 + 12 + 4 + 2 + 4 bytes.
  std::string body;
  const double xs[2] = {1.5, -7.25};
  const float ys[2] = {0.125f, 3.f};
  const std::int16_t zs[2] = {-3, 12};
  const std::uint32_t cs[2] = {0x00102030u, 0xFFA0B0C0u};  // alpha byte ignored
  for (int i = 0; i < 2; ++i) {
    put(body, xs[i]);
    for (int k = 0; k < 3; ++k) put(body, float(k));
    put(body, ys[i]);
    put(body, zs[i]);
    put(body, cs[i]);
  }
  const std::string text = std::string(kHead) +
                           "FIELDS x normal y z rgba\nSIZE 8 4 4 2 4\nTYPE F F F I U\n"
                           "COUNT 1 3 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n" +
                           body;
  const auto c = gmap::io::parse_pcd<double>(text, "b.pcd");
  ASSERT_EQ(c.points.rows(), 2);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(c.points(i, 0), xs[i]);
    EXPECT_EQ(c.points(i, 1), double(ys[i]));
    EXPECT_EQ(c.points(i, 2), double(zs[i]));
  }
  EXPECT_EQ(int(c.colors(0, 0)), 0x10);
  EXPECT_EQ(int(c.colors(0, 2)), 0x30);
  EXPECT_EQ(int(c.colors(1, 1)), 0xB0);
}

TEST(Pcd, LzfBackReferencesMayOverlapTheirOutput) {
  // "abc" as literals, then a back reference of length 6 at distance 3: "abcabcabc". Then a
  // long one (length code 7 + extra byte 3 = 10, + 2 = 12) at distance 1: 12 more 'c'.
  const std::string stream = std::string(
                                 "\x02"
                                 "abc",
                                 4) +
                             std::string("\x80\x02", 2) + std::string("\xe0\x03\x00", 3);
  std::string out(21, '\0');
  ASSERT_TRUE(gmap::io::detail::lzf_decompress(stream, out));
  EXPECT_EQ(out, "abcabcabc" + std::string(12, 'c'));
  std::string short_out(20, '\0'), long_out(22, '\0');
  EXPECT_FALSE(gmap::io::detail::lzf_decompress(stream, short_out));  // output overrun
  EXPECT_FALSE(gmap::io::detail::lzf_decompress(stream, long_out));   // stops short
  std::string o2(8, '\0');
  EXPECT_FALSE(gmap::io::detail::lzf_decompress("\x80\x05", o2));  // refers before the start
  EXPECT_FALSE(gmap::io::detail::lzf_decompress(std::string("\x05"
                                                            "ab",
                                                            3),
                                                o2));  // cut literal
}

TEST(Pcd, ReadsBinaryCompressedFieldsStoredOneAfterTheOther) {
  const float x[3] = {1, 2, 3}, y[3] = {-1, -2, -3}, z[3] = {0.5f, 0.25f, 0.125f};
  std::string soa;
  for (const float* f : {x, y, z})
    for (int i = 0; i < 3; ++i) put(soa, f[i]);
  const std::string lzf = lzf_literals(soa);
  std::string body;
  put(body, std::uint32_t(lzf.size()));
  put(body, std::uint32_t(soa.size()));
  body += lzf;
  const std::string head = std::string(kHead) +
                           "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 3\n"
                           "DATA binary_compressed\n";
  const auto c = gmap::io::parse_pcd<float>(head + body, "c.pcd");
  ASSERT_EQ(c.points.rows(), 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(c.points(i, 0), x[i]);
    EXPECT_EQ(c.points(i, 1), y[i]);
    EXPECT_EQ(c.points(i, 2), z[i]);
  }
  EXPECT_FALSE(c.has_colors());
  // The uncompressed size must be POINTS × record, and the stream must produce it exactly.
  std::string lie = body;
  lie[4] = char(soa.size() + 4);
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::parse_pcd(head + lie, "c.pcd"); }, "read_pcd",
      "'c.pcd': the uncompressed size 40 is not POINTS × 12 bytes per point = 36");
  std::string cut = body;
  cut[0] = char(lzf.size() - 1);
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::parse_pcd(head + cut, "c.pcd"); },
                                                "read_pcd",
                                                "does not decompress (LZF) to 36 bytes");
  std::string big = body;
  big[0] = char(0x7f);
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::parse_pcd(head + big, "c.pcd"); },
                                                "read_pcd", "the compressed size 127 exceeds");
}

TEST(Pcd, OrganizedCloudsKeepTheirNaNPointsAndShape) {
  const std::string text = std::string(kHead) +
                           "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\n"
                           "POINTS 4\nDATA ascii\n0 0 1\nnan nan nan\n1 0 1\n1 1 1\n";
  const auto c = gmap::io::parse_pcd<float>(text);
  EXPECT_EQ(c.width, 2);
  EXPECT_EQ(c.height, 2);
  ASSERT_EQ(c.points.rows(), 4);
  EXPECT_TRUE(std::isnan(c.points(1, 0)));
  EXPECT_EQ(c.points(3, 1), 1.f);
}

TYPED_TEST(PcdTyped, WriteThenReadIsExactInBothEncodings) {
  using Scalar = TypeParam;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  gmap::RowMatrix<Scalar> P(257, 3);
  for (Eigen::Index i = 0; i < P.size(); ++i) P.data()[i] = Scalar(u(rng));
  gmap::io::ColorMatrix C(257, 3);
  for (Eigen::Index i = 0; i < C.size(); ++i) C.data()[i] = std::uint8_t(rng());
  for (auto format : {gmap::io::PcdData::binary, gmap::io::PcdData::ascii})
    for (bool colours : {false, true}) {
      SCOPED_TRACE(std::to_string(int(format)) + (colours ? " with colours" : ""));
      const fs::path p = scratch("rt.pcd");
      gmap::io::write_pcd(p, P, colours ? C : gmap::io::ColorMatrix(), format);
      const auto back = gmap::io::read_pcd<Scalar>(p);
      EXPECT_EQ(back.points, P);
      EXPECT_EQ(back.has_colors(), colours);
      if (colours) {
        EXPECT_EQ(back.colors, C);
      }
      EXPECT_EQ(back.width, 257);
      EXPECT_EQ(back.height, 1);
    }
  // No temporary is left next to the file.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(scratch("").parent_path())) ++files;
  EXPECT_EQ(files, 1u);
}

TEST(PcdErrors, EveryBadHeaderNamesItsLine) {
  const std::string ok_fields = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n";
  auto expect_bad = [](const std::string& text, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::parse_pcd(text, "h.pcd"); },
                                                  "read_pcd", "'h.pcd'" + what);
  };
  expect_bad("", ": the header ends before its DATA line");
  expect_bad(ok_fields + "WIDTH 1\nHEIGHT 1\n", ":5: the header ends before its DATA line");
  expect_bad("FIELDS x y z\nSIZE 4 4\n", ":2: SIZE has 2 entries for 3 fields");
  expect_bad("SIZE 4 4 4\n", ":1: SIZE before FIELDS");
  expect_bad("FIELDS x y z\nSIZE 4 4 3\n", ":2: SIZE 3 is not 1, 2, 4 or 8");
  expect_bad("FIELDS x y z\nSIZE 4 4 16\n", ":2: SIZE '16' is not an integer in [1, 8]");
  expect_bad("FIELDS x y z\nSIZE 4 4 4\nTYPE F F D\n", ":3: TYPE 'D' is not F, I or U");
  expect_bad(ok_fields + "COUNT 1 0 1\n", ":4: COUNT '0' is not an integer in [1, 1048576]");
  expect_bad(ok_fields + "WIDTH -2\n", ":4: WIDTH '-2' is not an integer");
  expect_bad(ok_fields + "WIDTH 2 3\n", ":4: WIDTH needs one value");
  expect_bad(ok_fields + "HEIGHT 0\n", ":4: HEIGHT '0' is not an integer in [1, ");
  expect_bad(ok_fields + "VIEWPOINT 0 0 0 1 0 0\n", ":4: VIEWPOINT needs 7 numbers");
  expect_bad(ok_fields + "VIEWPOINT 0 0 0 nan 0 0 0\n", ":4: VIEWPOINT value 'nan' is not");
  expect_bad(ok_fields + "WIDTH 2\nHEIGHT 1\nPOINTS 3\nDATA ascii\n", ":7: POINTS 3 is not WIDTH");
  expect_bad(ok_fields + "WIDTH 1\nHEIGHT 1\nDATA lzma\n", ":6: DATA must be ascii, binary or");
  expect_bad(ok_fields + "COLOR 1\n", ":4: unknown header line 'COLOR'");
  expect_bad(ok_fields + "FIELDS x y z\n", ":4: 'FIELDS' appears twice in the header");
  expect_bad("FIELDS x y z\nWIDTH 1\nHEIGHT 1\nDATA ascii\n",
             ":4: the header needs FIELDS, SIZE and TYPE before DATA");
  expect_bad(ok_fields + "HEIGHT 1\nDATA ascii\n", ":5: the header needs WIDTH and HEIGHT");
  expect_bad("FIELDS x y w\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n0 0 0\n",
             ":6: the cloud has no x, y and z fields");
  expect_bad("FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n0 0 0\n",
             ":6: field 'z' is F of size 2");
  expect_bad(ok_fields + "WIDTH 1099511627776\nHEIGHT 2\nDATA binary\n",
             ":6: WIDTH × HEIGHT is too large");
}

TEST(PcdErrors, DataThatDoesNotMatchTheHeaderIsRefused) {
  const std::string head = std::string(kHead) + "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n";
  auto expect_bad = [](const std::string& text, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::parse_pcd(text, "d.pcd"); },
                                                  "read_pcd", "'d.pcd'" + what);
  };
  const std::string two = "WIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  expect_bad(head + two + "DATA ascii\n0 0 0\n", ": POINTS 2 needs more bytes than the 6");
  expect_bad(head + two + "DATA ascii\n0 0 0\n\n\n\n\n\n\n\n", ": ascii data ends after 1 of 2");
  expect_bad(head + two + "DATA ascii\n0 0 0\n1 2\n\n\n\n", ":11: point 1 has 2 values; the");
  expect_bad(head + two + "DATA ascii\n0 0 0\n1 two 3\n", ":11: value 'two' of field 'y' is not");
  expect_bad(head + two + "DATA binary\n" + std::string(20, '\0'),
             ": binary data holds 20 bytes; POINTS × 12 bytes per point need 24");
  expect_bad(head + two + "DATA binary_compressed\n1234567",
             ": binary_compressed data needs its two 4-byte sizes");
  std::string sizes;  // 20 points of 12 bytes cannot come from 1 byte of LZF (at most 88×)
  put(sizes, std::uint32_t(1));
  put(sizes, std::uint32_t(240));
  expect_bad(head + "WIDTH 20\nHEIGHT 1\nDATA binary_compressed\n" + sizes + "x",
             ": the uncompressed size 240 cannot come from 1 compressed bytes");
  const std::string colour =
      std::string(kHead) +
      "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nWIDTH 1\nHEIGHT 1\nDATA ascii\n0 0 0 -5\n";
  expect_bad(colour, ":9: colour '-5' is not a 32-bit unsigned integer");
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_pcd(scratch("")); },
                                                "read_pcd", "is a folder, not a file");
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_pcd(scratch("missing.pcd")); },
                                                "read_pcd", "cannot open '");
}

TEST(PcdErrors, WriterChecksItsArguments) {
  gmap::RowMatrix<float> P2(4, 2);
  gmap::test::expect_error([&] { gmap::io::write_pcd(scratch("w.pcd"), P2); }, "write_pcd",
                           "P has 2 columns; pass the points as a #P by 3 matrix");
  gmap::RowMatrix<float> P(4, 3);
  P.setZero();
  gmap::io::ColorMatrix C(3, 3);
  gmap::test::expect_error([&] { gmap::io::write_pcd(scratch("w.pcd"), P, C); }, "write_pcd",
                           "colors has 3 rows but P has 4");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::write_pcd(scratch("no_such_folder") / "w.pcd", P); }, "write_pcd",
      "cannot open '");
  EXPECT_FALSE(fs::exists(scratch("w.pcd")));
}
