// Tests for gmap/io/ply.hpp: round trips (float, double, with/without colours), hand-written
// ascii and big-endian files as independent oracles, skipped elements, and every error path.
#include "gmap/io/ply.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "../error_check.hpp"
#include "../file_size_limit.hpp"

namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / "gmap_test_io_ply";
  fs::create_directories(dir);
  return dir / name;
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

template <class Scalar>
gmap::RowMatrix<Scalar> random_cloud(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  gmap::RowMatrix<Scalar> P(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) P(i, c) = Scalar(u(rng));
  return P;
}

template <class Scalar>
class PlyTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PlyTyped, Scalars);

}  // namespace

template struct gmap::io::PlyCloud<float>;
template struct gmap::io::PlyCloud<double>;

TYPED_TEST(PlyTyped, RoundTripIsBitExact) {
  using Scalar = TypeParam;
  auto P = random_cloud<Scalar>(257, 7);
  const auto path = scratch(std::string("rt_") + typeid(Scalar).name() + ".ply");
  gmap::io::write_ply(path.string(), P);
  auto cloud = gmap::io::read_ply<Scalar>(path.string());
  ASSERT_EQ(cloud.points.rows(), P.rows());
  EXPECT_FALSE(cloud.has_colors());
  EXPECT_TRUE(cloud.points == P);  // stored in the input's own precision: exact
  // No temporary files are left behind.
  for (auto& e : fs::directory_iterator(path.parent_path()))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TYPED_TEST(PlyTyped, RoundTripWithColors) {
  using Scalar = TypeParam;
  auto P = random_cloud<Scalar>(64, 9);
  gmap::io::ColorMatrix C(64, 3);
  for (int i = 0; i < 64; ++i)
    for (int c = 0; c < 3; ++c) C(i, c) = std::uint8_t((i * 37 + c * 101) % 256);
  const auto path = scratch(std::string("rtc_") + typeid(Scalar).name() + ".ply");
  gmap::io::write_ply(path.string(), P, C);
  auto cloud = gmap::io::read_ply<Scalar>(path.string());
  ASSERT_TRUE(cloud.has_colors());
  EXPECT_TRUE(cloud.points == P);
  EXPECT_TRUE(cloud.colors == C);
  // Overwriting an existing file works (rename replaces it).
  gmap::io::write_ply(path.string(), P.topRows(3));
  EXPECT_EQ(gmap::io::read_ply<Scalar>(path.string()).points.rows(), 3);
}

TEST(Ply, WrittenHeaderIsBinaryLittleEndian) {
  gmap::RowMatrix<float> P(2, 3);
  P << 1, 2, 3, 4, 5, 6;
  const auto path = scratch("header.ply");
  gmap::io::write_ply(path.string(), P);
  std::ifstream in(path, std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto end = all.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(all.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(all.find("element vertex 2"), std::string::npos);
  const char* body = all.data() + end + 11;
  ASSERT_EQ(all.size() - (end + 11), 2u * 3u * 4u);
  // Decode the body by hand as little-endian float32.
  for (int k = 0; k < 6; ++k) {
    std::uint32_t u = 0;
    for (int b = 0; b < 4; ++b) u |= std::uint32_t(std::uint8_t(body[4 * k + b])) << (8 * b);
    float v;
    std::memcpy(&v, &u, 4);
    EXPECT_EQ(v, float(k + 1));
  }
}

TEST(Ply, ReadsAsciiWithExtraPropertiesAndFaces) {
  const auto path = scratch("ascii.ply");
  write_text(path,
             "ply\r\nformat ascii 1.0\ncomment hand written\n"
             "element vertex 3\nproperty float x\nproperty float nx\nproperty double y\n"
             "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
             "1 9 2 3 255 0 10\n-1.5 9 0.25 4e2 1 2 3\n0 0 0 0 7 8 9\n3 0 1 2\n");
  auto cloud = gmap::io::read_ply<double>(path.string());
  ASSERT_EQ(cloud.points.rows(), 3);
  EXPECT_EQ(cloud.points(0, 0), 1.0);
  EXPECT_EQ(cloud.points(0, 1), 2.0);
  EXPECT_EQ(cloud.points(0, 2), 3.0);
  EXPECT_EQ(cloud.points(1, 0), -1.5);
  EXPECT_EQ(cloud.points(1, 1), 0.25);
  EXPECT_EQ(cloud.points(1, 2), 400.0);
  ASSERT_TRUE(cloud.has_colors());
  EXPECT_EQ(cloud.colors(0, 0), 255);
  EXPECT_EQ(cloud.colors(0, 2), 10);
  EXPECT_EQ(cloud.colors(2, 1), 8);
}

TEST(Ply, ReadsBigEndianAfterASkippedElement) {
  // A 'camera' element with a list precedes the vertices; values are big-endian.
  std::string body;
  auto be = [&](const void* p, int n) {
    const char* c = static_cast<const char*>(p);
    for (int i = n - 1; i >= 0; --i) body.push_back(c[i]);
  };
  std::uint8_t cnt = 2;
  std::int16_t a = 5, b = -6;
  body.push_back(char(cnt));
  be(&a, 2);
  be(&b, 2);
  const double xyz[2][3] = {{0.5, -2.0, 8.0}, {1e-3, 3.0, -7.25}};
  for (auto& r : xyz) {
    for (double v : r) {
      float f = float(v);
      be(&f, 4);
    }
    std::int32_t extra = 42;
    be(&extra, 4);
  }
  const auto path = scratch("big.ply");
  write_text(path,
             "ply\nformat binary_big_endian 1.0\nelement camera 1\n"
             "property list uchar short ids\nelement vertex 2\nproperty float x\n"
             "property float y\nproperty float z\nproperty int tag\nend_header\n" +
                 body);
  auto cloud = gmap::io::read_ply<float>(path.string());
  ASSERT_EQ(cloud.points.rows(), 2);
  EXPECT_FALSE(cloud.has_colors());
  for (int i = 0; i < 2; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(cloud.points(i, c), float(xyz[i][c]));
}

TEST(Ply, FloatColorsAreScaled) {
  const auto path = scratch("fcolor.ply");
  write_text(path,
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
             "property float z\nproperty float red\nproperty float green\nproperty float blue\n"
             "end_header\n0 0 0 1.0 0.5 -1\n");
  auto cloud = gmap::io::read_ply(path.string());
  ASSERT_TRUE(cloud.has_colors());
  EXPECT_EQ(cloud.colors(0, 0), 255);
  EXPECT_EQ(cloud.colors(0, 1), 128);
  EXPECT_EQ(cloud.colors(0, 2), 0);
}

TEST(Ply, EmptyCloudRoundTrips) {
  const auto path = scratch("empty.ply");
  gmap::io::write_ply(path.string(), gmap::RowMatrix<float>(0, 3));
  EXPECT_EQ(gmap::io::read_ply(path.string()).points.rows(), 0);
}

namespace {
void expect_runtime_error_naming(const fs::path& path, const std::string& what) {
  try {
    gmap::io::read_ply(path.string());
    ADD_FAILURE() << "no throw for " << what;
  } catch (const gmap::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("[gmap] read_ply: "), std::string::npos) << msg;
    EXPECT_NE(msg.find(path.string()), std::string::npos) << what << ": " << msg;
  }
}
}  // namespace

TEST(PlyErrors, BadFilesThrowNamingTheFile) {
  expect_runtime_error_naming(scratch("does_not_exist.ply"), "missing file");
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  const std::pair<const char*, std::string> cases[] = {
      {"magic.ply", "PLY\nformat ascii 1.0\nend_header\n"},
      {"format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n"},
      {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"},
      {"novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n"},
      {"noxyz.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
       "property float y\nend_header\n1 2\n"},
      {"badtype.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n"},
      {"badline.ply", "ply\nformat ascii 1.0\nbogus line\nend_header\n"},
      {"badcount.ply", "ply\nformat ascii 1.0\nelement vertex -3\nend_header\n"},
      {"orphan.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n"},
      {"short_ascii.ply", head + "1 2 3\n"},
      {"nonnumeric.ply", head + "1 2 3\n4 five 6\n"},
      {"short_bin.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
       "property float x\nproperty float y\nproperty float z\nend_header\n"
       "0123456789abcdef"},
      {"listcount.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int a\n"
       "end_header\n"},
  };
  for (const auto& [name, text] : cases) {
    const auto path = scratch(name);
    write_text(path, text);
    expect_runtime_error_naming(path, name);
  }
}

TEST(PlyErrors, WriteErrors) {
  gmap::RowMatrix<float> P2(4, 2);
  P2.setZero();
  EXPECT_THROW(gmap::io::write_ply(scratch("w.ply").string(), P2), gmap::invalid_argument);
  gmap::RowMatrix<float> P(4, 3);
  P.setZero();
  gmap::io::ColorMatrix C(3, 3);
  C.setZero();
  try {
    gmap::io::write_ply(scratch("w.ply").string(), P, C);
    ADD_FAILURE() << "no throw for colour rows";
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] write_ply: "), std::string::npos);
  }
  const std::string bad = (scratch("no_such_folder") / "x.ply").string();
  try {
    gmap::io::write_ply(bad, P);
    ADD_FAILURE() << "no throw for a missing folder";
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

// Counts are never trusted before they are checked against the bytes that follow: each case is
// refused with runtime_error, without a huge allocation or a long loop (undefined behaviour or a
// std::bad_alloc before the fix).
TEST(PlyErrors, CountsAreCheckedAgainstTheData) {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::string list_head = "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz +
                                "property list uchar int idx\nend_header\n";
  const std::pair<const char*, std::string> cases[] = {
      {"list_inf.ply", list_head + "0 0 0 inf 1\n"},
      {"list_huge.ply", list_head + "0 0 0 1e300 1\n"},
      {"list_nan.ply", list_head + "0 0 0 nan 1\n"},
      {"list_neg.ply", list_head + "0 0 0 -1 1\n"},
      {"list_frac.ply", list_head + "0 0 0 1.5 1 2\n"},
      {"list_long.ply", list_head + "0 0 0 3 1 2\n"},
      {"ascii_1e9.ply",
       "ply\nformat ascii 1.0\nelement vertex 1000000000\n" + xyz + "end_header\n0 0 0\n"},
      {"ascii_2e62.ply",
       "ply\nformat ascii 1.0\nelement vertex 4611686018427387904\n" + xyz + "end_header\n0 0 0\n"},
      {"bin_1e9.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n" + xyz +
                          "end_header\n" + std::string(12, '\0')},
      {"bin_face_huge.ply",
       "ply\nformat binary_little_endian 1.0\nelement face 4611686018427387904\n"
       "property uchar flag\nelement vertex 1\n" +
           xyz + "end_header\n" + std::string(13, '\0')},
      {"count_trailing.ply",
       "ply\nformat ascii 1.0\nelement vertex 1 2\n" + xyz + "end_header\n0 0 0\n"},
  };
  for (const auto& [name, text] : cases) {
    const auto path = scratch(name);
    write_text(path, text);
    expect_runtime_error_naming(path, name);
  }
}

TEST(Ply, PropertylessElementWithAHugeCountTakesNoBytes) {
  // A binary element without properties occupies no bytes whatever its count: it is skipped at
  // once (the reader used to loop 2^62 times).
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  float v[3] = {1.5f, -2.f, 3.25f};
  std::string body(12, '\0');
  std::memcpy(body.data(), v, 12);
  const std::string text =
      "ply\nformat binary_little_endian 1.0\nelement marker 4611686018427387904\n"
      "element vertex 1\n" +
      xyz + "end_header\n" + body;
  const auto cloud = gmap::io::parse_ply<float>(text, "marker.ply");
  ASSERT_EQ(cloud.points.rows(), 1);
  EXPECT_EQ(cloud.points(0, 0), 1.5f);
  EXPECT_EQ(cloud.points(0, 1), -2.f);
  EXPECT_EQ(cloud.points(0, 2), 3.25f);
}

TYPED_TEST(PlyTyped, ParseFromMemoryEqualsReadFromFile) {
  using Scalar = TypeParam;
  const auto path = scratch("memory.ply");
  const auto P = random_cloud<Scalar>(57, 11);
  gmap::io::write_ply(path.string(), P);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto a = gmap::io::parse_ply<Scalar>(bytes);
  const auto b = gmap::io::read_ply<Scalar>(path.string());
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.points, P);
  try {
    gmap::io::parse_ply<Scalar>(bytes.substr(0, bytes.size() - 5), "cut.ply");
    ADD_FAILURE() << "a truncated buffer was accepted";
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'cut.ply'"), std::string::npos) << e.what();
  }
}

TEST(PlyErrors, ListsAndSkippedElementsThatEndEarlyAreNamed) {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  auto expect_bad = [](const std::string& text, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_ply<float>(text, "m.ply"); }, "read_ply", "'m.ply' " + what);
  };
  const std::string bin = "ply\nformat binary_little_endian 1.0\n";
  const std::string v12(12, '\0');
  // A vertex list with a negative (signed) count, or with items past the end of the data.
  expect_bad(
      bin + "element vertex 1\n" + xyz + "property list char int idx\nend_header\n" + v12 + "\xff",
      "is truncated or malformed at vertex 0 of 1");
  expect_bad(bin + "element vertex 1\n" + xyz + "property list uchar int idx\nend_header\n" + v12 +
                 "\x05" + std::string(8, '\0'),
             "is truncated or malformed at vertex 0 of 1");
  // An element before 'vertex' whose list items run past the end (binary) ...
  expect_bad(bin + "element face 1\nproperty list uchar int vertex_indices\nelement vertex 1\n" +
                 xyz + "end_header\n\xc8" + std::string(16, '\0'),
             "ends inside element 'face'");
  // ... or with fewer lines than its count (ascii).
  expect_bad(
      "ply\nformat ascii 1.0\nelement face 2\nproperty list uchar int vertex_indices\n"
      "element vertex 0\n" +
          xyz + "end_header\n3 0 1 2\n",
      "ends inside element 'face'");
}

TEST(PlyErrors, AFailedWriteKeepsThePreviousFile) {
  const fs::path dir = scratch("failed_write");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "c.ply").string();
  const auto small = random_cloud<float>(3, 1);
  gmap::io::write_ply(path, small);
  const auto big = random_cloud<float>(20000, 2);
  {
    gmap::test::FileSizeLimit limit(4096);  // the write fails as on a full disk
    gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::write_ply(path, big); },
                                                  "write_ply", "writing '" + path + "' failed");
  }
  EXPECT_EQ(gmap::io::read_ply<float>(path).points, small);
  fs::create_directories(dir / "d.ply" / "inside");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::write_ply((dir / "d.ply").string(), small); }, "write_ply",
      "cannot rename the temporary file onto '" + (dir / "d.ply").string() + "': ");
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 2u);  // c.ply and the folder d.ply: no temporary left behind
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_ply<float>(dir.string()); },
                                                "read_ply", "is a folder, not a file");
  fs::remove_all(dir);
}
