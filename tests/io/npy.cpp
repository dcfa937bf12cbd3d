// Tests of gmap/io/npy.hpp: byte-level agreement with the NumPy format specification (headers
// built by hand here, independently of the writer), round trips for every dtype, and every error
// path.
#include "gmap/io/npy.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../error_check.hpp"
#include "../file_size_limit.hpp"

namespace fs = std::filesystem;

namespace {

fs::path tmp_dir() {
  const fs::path d = fs::temp_directory_path() / ("gmap_test_npy_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

// A .npy v1.0 file per the NumPy spec: magic, version, little-endian u16 header length, the
// dict padded with spaces and terminated by '\n' so that the data starts at a multiple of 64.
std::string make_npy(const std::string& dict, const std::string& payload, int major = 1) {
  std::string h = dict;
  const std::size_t pre = major == 1 ? 10 : 12;
  while ((pre + h.size() + 1) % 64 != 0) h += ' ';
  h += '\n';
  std::string out = "\x93NUMPY";
  out += char(major);
  out += char(0);
  if (major == 1) {
    out += char(h.size() & 0xff);
    out += char((h.size() >> 8) & 0xff);
  } else {
    for (int i = 0; i < 4; ++i) out += char((h.size() >> (8 * i)) & 0xff);
  }
  return out + h + payload;
}

template <class T>
std::string raw(const std::vector<T>& v) {
  std::string s(v.size() * sizeof(T), '\0');
  std::memcpy(s.data(), v.data(), s.size());
  return s;
}

template <class T>
struct NpyTyped : ::testing::Test {};
using Types = ::testing::Types<float, double, std::int32_t, std::int64_t, std::uint8_t>;
TYPED_TEST_SUITE(NpyTyped, Types);

template <class T>
const char* descr() {
  if constexpr (std::is_same_v<T, float>)
    return "<f4";
  else if constexpr (std::is_same_v<T, double>)
    return "<f8";
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return "<i4";
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return "<i8";
  else
    return "|u1";
}

}  // namespace

TYPED_TEST(NpyTyped, WriterMatchesTheSpecByteForByte) {
  using T = TypeParam;
  std::vector<T> v(7 * 3);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = T(i * 3 + 1);
  const fs::path p = tmp_dir() / (std::string("spec_") + descr<T>()[1] + ".npy");
  gmap::io::write_npy(p, v.data(), {7, 3});
  // NumPy's own header text for this array (numpy.lib.format.header_data_from_array_1_0).
  const std::string expect = make_npy(
      std::string("{'descr': '") + descr<T>() + "', 'fortran_order': False, 'shape': (7, 3), }",
      raw(v));
  EXPECT_EQ(slurp(p), expect);
  for (const auto& e : fs::directory_iterator(p.parent_path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TYPED_TEST(NpyTyped, RoundTripsEveryShape) {
  using T = TypeParam;
  std::mt19937 rng(7);
  for (const std::vector<std::int64_t>& shape :
       std::vector<std::vector<std::int64_t>>{{}, {0}, {5}, {4, 3}, {2, 3, 4}, {0, 3}}) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    std::vector<T> v(static_cast<std::size_t>(n));
    for (auto& x : v) x = T(rng() % 200);
    const fs::path p = tmp_dir() / "rt.npy";
    gmap::io::write_npy(p, v.data(), shape);
    const gmap::io::NpyArray a = gmap::io::read_npy(p);
    EXPECT_EQ(a.shape, shape);
    EXPECT_EQ(a.dtype, gmap::io::detail::npy_dtype_of<T>());
    EXPECT_EQ(a.values<T>(), v);
  }
}

TEST(Npy, OneDimensionalShapeHasATrailingComma) {
  const float v[3] = {1, 2, 3};
  const fs::path p = tmp_dir() / "v.npy";
  gmap::io::write_npy(p, v, {3});
  EXPECT_EQ(slurp(p), make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }",
                               raw(std::vector<float>{1, 2, 3})));
}

TEST(Npy, ReadsHandMadeFilesIncludingVersion2AndDoubleQuotes) {
  const std::vector<double> v{1.5, -2.25, 3e10, 0.0};
  const fs::path p = tmp_dir() / "hand.npy";
  spit(p, make_npy("{\"descr\": \"<f8\", \"fortran_order\": False, \"shape\": (2, 2)}", raw(v), 2));
  const auto M = gmap::io::read_npy_matrix<double>(p);
  ASSERT_EQ(M.rows(), 2);
  ASSERT_EQ(M.cols(), 2);
  EXPECT_EQ(M(0, 0), 1.5);
  EXPECT_EQ(M(0, 1), -2.25);
  EXPECT_EQ(M(1, 0), 3e10);
  // Key order is free in the spec.
  spit(p, make_npy("{'shape': (4,), 'fortran_order': False, 'descr': '<f8'}", raw(v)));
  EXPECT_EQ(gmap::io::read_npy(p).values<double>(), v);
}

TEST(Npy, EigenMatrixIsWrittenInCOrderWhateverItsStorage) {
  Eigen::Matrix<float, 2, 3, Eigen::ColMajor> M;
  M << 1, 2, 3, 4, 5, 6;
  const fs::path p = tmp_dir() / "m.npy";
  gmap::io::write_npy_matrix(p, M);
  EXPECT_EQ(gmap::io::read_npy(p).values<float>(), (std::vector<float>{1, 2, 3, 4, 5, 6}));
  const auto R = gmap::io::read_npy_matrix<float>(p, 3);
  EXPECT_TRUE(R.isApprox(M.cast<float>()));
  gmap::io::write_npy_matrix(p, M, /*as_vector=*/true);
  EXPECT_EQ(gmap::io::read_npy(p).shape, (std::vector<std::int64_t>{6}));
  EXPECT_EQ(gmap::io::read_npy_matrix<double>(p).rows(), 6);
}

TEST(Npy, ValuesConvertBetweenTypes) {
  const std::vector<std::int64_t> v{-3, 0, 9};
  const fs::path p = tmp_dir() / "c.npy";
  gmap::io::write_npy(p, v.data(), {3});
  EXPECT_EQ(gmap::io::read_npy(p).values<double>(), (std::vector<double>{-3, 0, 9}));
}

TEST(Npy, BadFilesThrowRuntimeErrorNamingTheFile) {
  const fs::path p = tmp_dir() / "bad.npy";
  const std::string payload = raw(std::vector<float>{1, 2, 3, 4});
  auto expect_bad = [&](const std::string& bytes, const char* what) {
    spit(p, bytes);
    try {
      gmap::io::read_npy(p);
      ADD_FAILURE() << "no throw for " << what;
    } catch (const gmap::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("[gmap] read_npy"), std::string::npos);
    }
  };
  const std::string ok_dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }";
  expect_bad("", "empty");
  expect_bad("\x93NUMPX\x01\x00", "magic");
  expect_bad(make_npy(ok_dict, payload).substr(0, 30), "truncated header");
  expect_bad(make_npy(ok_dict, payload.substr(0, 12)), "truncated data");
  expect_bad(make_npy("{'descr': '>f4', 'fortran_order': False, 'shape': (4,), }", payload),
             "big endian");
  expect_bad(make_npy("{'descr': '<c8', 'fortran_order': False, 'shape': (2,), }", payload),
             "complex");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': True, 'shape': (4,), }", payload),
             "fortran");
  expect_bad(make_npy("{'descr': '<f4', 'shape': (4,), }", payload), "no fortran_order");
  expect_bad(make_npy("{'fortran_order': False, 'shape': (4,), }", payload), "no descr");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': False, }", payload), "no shape");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (-4,), }", payload),
             "negative");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': 4, }", payload),
             "shape not tuple");
  std::string v9 = make_npy(ok_dict, payload);
  v9[6] = 9;
  expect_bad(v9, "version");
  EXPECT_THROW(gmap::io::read_npy(tmp_dir() / "does_not_exist.npy"), gmap::runtime_error);
}

TEST(Npy, MatrixReaderChecksRankAndColumns) {
  const fs::path p = tmp_dir() / "r3.npy";
  const std::vector<float> v(8, 1.f);
  gmap::io::write_npy(p, v.data(), {2, 2, 2});
  EXPECT_THROW(gmap::io::read_npy_matrix<float>(p), gmap::runtime_error);
  gmap::io::write_npy(p, v.data(), {4, 2});
  EXPECT_THROW(gmap::io::read_npy_matrix<float>(p, 3), gmap::runtime_error);
  EXPECT_EQ(gmap::io::read_npy_matrix<float>(p, 2).rows(), 4);
}

TEST(Npy, WriteErrors) {
  const float v[2] = {1, 2};
  EXPECT_THROW(gmap::io::write_npy(tmp_dir() / "neg.npy", v, {-1}), gmap::invalid_argument);
  EXPECT_THROW(gmap::io::write_npy<float>(tmp_dir() / "null.npy", nullptr, {2}),
               gmap::invalid_argument);
  EXPECT_THROW(gmap::io::write_npy(tmp_dir() / "no_such_dir" / "x.npy", v, {2}),
               gmap::runtime_error);
}

TEST(Npy, ShapeWhoseProductOverflowsOrExceedsTheFileIsRefused) {
  const fs::path p = tmp_dir() / "overflow.npy";
  const std::string payload = raw(std::vector<float>{1, 2, 3, 4});
  // 2^40 · 2^40 · 2^40 wraps std::int64_t (and to a small number modulo 2^64 · itemsize).
  for (const char* shape :
       {"(1099511627776, 1099511627776, 1099511627776)",
        "(281474976710656, 281474976710656, 65536)", "(4294967296, 4294967297)", "(5,)"}) {
    spit(p,
         make_npy(std::string("{'descr': '<f4', 'fortran_order': False, 'shape': ") + shape + ", }",
                  payload));
    EXPECT_THROW(gmap::io::read_npy(p), gmap::runtime_error) << shape;
  }
  // An extent of 0 makes the array empty whatever the others are.
  spit(p, make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (281474976710656, "
                   "281474976710656, 0), }",
                   ""));
  const auto a = gmap::io::read_npy(p);
  EXPECT_EQ(a.numel(), 0);
  EXPECT_TRUE(a.values<double>().empty());
  // numel() itself refuses an overflowing shape built by hand.
  gmap::io::NpyArray h;
  h.shape = {std::int64_t(1) << 40, std::int64_t(1) << 40};
  EXPECT_THROW(h.numel(), gmap::runtime_error);
  h.shape = {4, 1};  // and values() a shape the bytes do not hold
  EXPECT_THROW(h.values<float>(), gmap::runtime_error);
}

TEST(Npy, ValuesRefuseWhatTheTargetTypeCannotHold) {
  const fs::path p = tmp_dir() / "convert.npy";
  auto expect_refused = [&](auto value, auto target, const char* what) {
    using S = decltype(value);
    using T = decltype(target);
    const std::vector<S> v{S(1), value};
    gmap::io::write_npy(p, v.data(), {2});
    try {
      gmap::io::read_npy(p).values<T>();
      ADD_FAILURE() << "no throw for " << what;
    } catch (const gmap::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("NpyArray::values: element 1"), std::string::npos)
          << e.what();
    }
  };
  expect_refused(std::numeric_limits<double>::quiet_NaN(), std::int64_t{}, "NaN to int64");
  expect_refused(std::numeric_limits<float>::infinity(), std::int32_t{}, "inf to int32");
  expect_refused(1e30, std::int64_t{}, "1e30 to int64");
  expect_refused(9223372036854775808.0, std::int64_t{}, "2^63 to int64");
  expect_refused(2.5, std::int32_t{}, "a fraction to int32");
  expect_refused(-1.0, std::uint8_t{}, "-1 to uint8");
  expect_refused(std::int64_t{300}, std::uint8_t{}, "300 to uint8");
  expect_refused(std::int64_t{1} << 40, std::int32_t{}, "2^40 to int32");
  expect_refused(std::int32_t{-1}, std::uint64_t{}, "-1 to uint64");
  expect_refused(std::int32_t{2}, bool{}, "2 to bool");
  // The edges that fit are kept exactly.
  const std::vector<double> edge{-9223372036854775808.0, 9223372036854774784.0, -0.0};
  gmap::io::write_npy(p, edge.data(), {3});
  const auto e = gmap::io::read_npy(p).values<std::int64_t>();
  EXPECT_EQ(e[0], std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(e[1], std::int64_t(9223372036854774784LL));
  EXPECT_EQ(e[2], 0);
  const std::vector<std::int64_t> small{0, 255};
  gmap::io::write_npy(p, small.data(), {2});
  EXPECT_EQ(gmap::io::read_npy(p).values<std::uint8_t>(), (std::vector<std::uint8_t>{0, 255}));
}

// Writers of one path from several threads never share a temporary file: the file always reads
// back as one of the written arrays, whole, and no temporary is left.
TEST(Npy, ConcurrentWritersOfOnePathNeverTearTheFile) {
  const fs::path dir = tmp_dir() / "concurrent";
  fs::create_directories(dir);
  const fs::path p = dir / "shared.npy";
  std::vector<std::thread> writers;
  for (int t = 0; t < 4; ++t)
    writers.emplace_back([&, t] {
      const std::vector<std::int64_t> v(1000, t);
      for (int r = 0; r < 50; ++r) gmap::io::write_npy(p, v.data(), {1000});
    });
  for (auto& w : writers) w.join();
  const auto values = gmap::io::read_npy(p).values<std::int64_t>();
  ASSERT_EQ(values.size(), 1000u);
  for (auto x : values) EXPECT_EQ(x, values[0]);
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Npy, EveryHeaderDefectIsNamed) {
  const std::string f4 = raw(std::vector<float>{1, 2, 3, 4});
  auto expect_bad = [](const std::string& bytes, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_npy(bytes, "h.npy"); }, "read_npy",
        "'h.npy' is not a valid .npy v1.0 file: " + what + "; write it with numpy.save");
  };
  expect_bad(std::string("\x93NUMPY\x02\x00\x05\x00\x00", 11), "truncated header");
  expect_bad(make_npy("{'fortran_order' False, 'shape' (4,), 'descr' '<f4'}", f4),
             "header key 'descr' has no value");
  expect_bad(make_npy("{'descr': <f4, 'fortran_order': False, 'shape': (4,), }", f4), "bad descr");
  expect_bad(make_npy("{'fortran_order': False, 'shape': (4,), 'descr': '<f4}", f4), "bad descr");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': 0, 'shape': (4,), }", f4),
             "bad fortran_order");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (4, }", f4), "bad shape");
  expect_bad(
      make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (281474976710657,), }", f4),
      "shape entry too large");
  expect_bad(make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (), }", ""),
             "truncated data (0 bytes, shape needs 4)");
  // The same 0-d array with its one value is accepted.
  const auto a = gmap::io::parse_npy(
      make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (), }", f4.substr(0, 4)),
      "h.npy");
  EXPECT_TRUE(a.shape.empty());
  EXPECT_EQ(a.values<float>(), std::vector<float>{1.f});
}

TEST(Npy, AFailedWriteKeepsThePreviousFileAndLeavesNoTemporary) {
  const fs::path dir = tmp_dir() / "failed_write";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path p = dir / "a.npy";
  const std::vector<float> small{1, 2};
  gmap::io::write_npy(p, small.data(), {2});
  const std::string before = slurp(p);
  const std::vector<float> big(1 << 16, 3.f);
  {
    gmap::test::FileSizeLimit limit(4096);  // the write fails as on a full disk
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::write_npy(p, big.data(), {1 << 16}); }, "write_npy",
        "failed; is the disk full?");
  }
  EXPECT_EQ(slurp(p), before);
  // The rename fails when the target is a folder that is not empty; the folder is untouched.
  fs::create_directories(dir / "b.npy" / "inside");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::write_npy(dir / "b.npy", small.data(), {2}); }, "write_npy",
      "cannot rename '" + (dir / "b.npy").string() + ".tmp-");
  EXPECT_TRUE(fs::is_directory(dir / "b.npy" / "inside"));
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(dir)) left.push_back(e.path().filename().string());
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"a.npy", "b.npy"}));
  // A folder given as the file to read is refused by name (it used to read as an empty file).
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_npy(dir); }, "read_npy",
                                                "is a folder, not a file");
  fs::remove_all(dir);
}
