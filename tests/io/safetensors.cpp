// Tests for gmap/io/safetensors.hpp: hand-built files (an independent writer), dtype conversions
// against brute-force oracles, round trips, and every error path of the reader and the writer.
#include "gmap/io/safetensors.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "../error_check.hpp"
#include "../file_size_limit.hpp"
#include "gmap/io.hpp"

namespace fs = std::filesystem;
using gmap::io::DType;
using gmap::io::Metadata;
using gmap::io::Tensor;
using gmap::io::TensorMap;
using Bytes = std::vector<std::uint8_t>;

namespace {

// ---- an independent, plain safetensors writer used as the oracle ----
Bytes make_file(const std::string& header, const Bytes& data) {
  Bytes out;
  out.reserve(8 + header.size() + data.size());
  const std::uint64_t n = header.size();
  for (int k = 0; k < 8; ++k) out.push_back(std::uint8_t(n >> (8 * k)));
  for (char c : header) out.push_back(std::uint8_t(c));
  for (std::uint8_t b : data) out.push_back(b);
  return out;
}

template <class T>
void append(Bytes& b, T v) {
  std::uint8_t raw[sizeof(T)];
  std::memcpy(raw, &v, sizeof(T));  // the test machine is little-endian, like the format
  b.insert(b.end(), raw, raw + sizeof(T));
}

TensorMap parse(const Bytes& b, Metadata* m = nullptr) { return gmap::io::parse_safetensors(b, m); }

std::string parse_error(const Bytes& b) {
  try {
    parse(b);
  } catch (const gmap::runtime_error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("WRONG EXCEPTION TYPE: ") + e.what();
  }
  return "NO ERROR";
}

// Value of a binary float with `eb` exponent / `mb` mantissa bits, written from the definition.
double decode_by_definition(std::uint32_t bits, int eb, int mb) {
  const std::uint32_t sign = bits >> (eb + mb);
  const std::uint32_t e = (bits >> mb) & ((1u << eb) - 1);
  const std::uint32_t m = bits & ((1u << mb) - 1);
  const int bias = (1 << (eb - 1)) - 1;
  double v;
  if (e == 0)
    v = double(m) / std::pow(2.0, mb) * std::pow(2.0, 1 - bias);
  else if (e == (1u << eb) - 1)
    v = m ? NAN : INFINITY;
  else
    v = (1.0 + double(m) / std::pow(2.0, mb)) * std::pow(2.0, int(e) - bias);
  return sign ? -v : v;
}

// Nearest finite value (ties to the even bit pattern) by exhaustive search; ±inf past the
// largest finite value plus half an ulp (IEEE overflow rule).
std::uint16_t nearest_by_search(double x, int eb, int mb) {
  const int total = 1 + eb + mb;
  double best_d = INFINITY;
  std::uint32_t best = 0;
  double max_finite = 0, max_ulp = 0;
  for (std::uint32_t b = 0; b < (1u << total); ++b) {
    const double v = decode_by_definition(b, eb, mb);
    if (!std::isfinite(v)) continue;
    if (v > max_finite) max_finite = v, max_ulp = v - decode_by_definition(b - 1, eb, mb);
    if (std::signbit(v) != std::signbit(x)) continue;
    const double d = std::fabs(v - x);
    if (d < best_d || (d == best_d && (b & 1) == 0 && (best & 1) == 1)) best_d = d, best = b;
  }
  if (std::fabs(x) >= max_finite + max_ulp / 2) {
    const std::uint32_t inf = ((1u << eb) - 1) << mb;
    return std::uint16_t((std::signbit(x) ? 1u << (eb + mb) : 0u) | inf);
  }
  return std::uint16_t(best);
}

fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("gmap_safetensors_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

}  // namespace

// ---------------------------------------------------------------- reading hand-built files

TEST(Safetensors, ReadsHandBuiltFile) {
  Bytes data;
  for (float v : {1.5f, -2.0f, 3.25f, 0.0f, 1e-3f, 7.0f}) append(data, v);  // w: 2x3 F32
  for (double v : {0.1, -0.2}) append(data, v);                             // b: (2) F64
  append<std::int64_t>(data, -5);                                           // n: () I64
  const std::string header = R"({"w":{"dtype":"F32","shape":[2,3],"data_offsets":[0,24]},)"
                             R"("b":{"shape":[2],"dtype":"F64","data_offsets":[24,40]},)"
                             R"( "n" : {"dtype":"I64","shape":[],"data_offsets":[40,48]},)"
                             R"("__metadata__":{"format":"pt","note":"a\"b\u00e9"}}   )";
  Metadata meta;
  TensorMap m = parse(make_file(header, data), &meta);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m["w"].dtype, DType::F32);
  EXPECT_EQ(m["w"].shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(m["w"].values, (std::vector<double>{1.5, -2.0, 3.25, 0.0, double(1e-3f), 7.0}));
  EXPECT_EQ(m["b"].dtype, DType::F64);
  EXPECT_EQ(m["b"].values, (std::vector<double>{0.1, -0.2}));
  EXPECT_EQ(m["n"].dtype, DType::I64);
  EXPECT_TRUE(m["n"].shape.empty());
  EXPECT_EQ(m["n"].values, (std::vector<double>{-5.0}));
  EXPECT_EQ(meta.at("format"), "pt");
  EXPECT_EQ(meta.at("note"), "a\"b\xc3\xa9");
  // The matrix view of the tensor library agrees.
  auto W = m["w"].matrix<float>();
  EXPECT_EQ(W(1, 2), 7.0f);
}

TEST(Safetensors, ReadsEveryDtype) {
  Bytes data;
  append<std::uint16_t>(data, 0x3C00);  // F16 1.0
  append<std::uint16_t>(data, 0xC000);  // F16 -2.0
  append<std::uint16_t>(data, 0x3F80);  // BF16 1.0
  append<std::uint16_t>(data, 0x4049);  // BF16 3.140625
  append<std::int32_t>(data, -7);
  data.push_back(200);  // U8
  data.push_back(1);    // BOOL
  data.push_back(0);
  const std::string header = R"({"h":{"dtype":"F16","shape":[2],"data_offsets":[0,4]},)"
                             R"("bf":{"dtype":"BF16","shape":[2],"data_offsets":[4,8]},)"
                             R"("i":{"dtype":"I32","shape":[1],"data_offsets":[8,12]},)"
                             R"("u":{"dtype":"U8","shape":[1],"data_offsets":[12,13]},)"
                             R"("z":{"dtype":"BOOL","shape":[2],"data_offsets":[13,15]}})";
  TensorMap m = parse(make_file(header, data));
  EXPECT_EQ(m["h"].values, (std::vector<double>{1.0, -2.0}));
  EXPECT_EQ(m["bf"].values, (std::vector<double>{1.0, 3.140625}));
  EXPECT_EQ(m["i"].values, (std::vector<double>{-7.0}));
  EXPECT_EQ(m["u"].values, (std::vector<double>{200.0}));
  EXPECT_EQ(m["z"].values, (std::vector<double>{1.0, 0.0}));
}

TEST(Safetensors, EmptyAndZeroSizedTensors) {
  TensorMap m = parse(make_file("{}", {}));
  EXPECT_TRUE(m.empty());
  m = parse(make_file(R"({"e":{"dtype":"F32","shape":[0,4],"data_offsets":[0,0]}})", {}));
  EXPECT_EQ(m["e"].values.size(), 0u);
  EXPECT_EQ(m["e"].shape, (std::vector<std::int64_t>{0, 4}));
}

// ---------------------------------------------------------------- dtype conversions

TEST(SafetensorsDtype, HalfDecodesExactlyForEveryBitPattern) {
  for (std::uint32_t b = 0; b < 65536; ++b) {
    const double want = decode_by_definition(b, 5, 10);
    const double got = gmap::io::detail::half_to_double(std::uint16_t(b));
    if (std::isnan(want)) {
      EXPECT_TRUE(std::isnan(got)) << b;
    } else {
      ASSERT_EQ(got, want) << "bits " << b;
      ASSERT_EQ(std::signbit(got), std::signbit(want)) << "bits " << b;
    }
  }
}

TEST(SafetensorsDtype, BFloat16DecodesExactlyForEveryBitPattern) {
  for (std::uint32_t b = 0; b < 65536; ++b) {
    const double want = decode_by_definition(b, 8, 7);
    const double got = gmap::io::detail::bfloat16_to_double(std::uint16_t(b));
    if (std::isnan(want))
      EXPECT_TRUE(std::isnan(got)) << b;
    else
      ASSERT_EQ(got, want) << "bits " << b;
  }
}

TEST(SafetensorsDtype, EncodingRoundsToNearestEven) {
  std::mt19937_64 rng(42);
  std::vector<double> xs = {
      0.0,    -0.0,  1.0, 65504.0,          65519.99,         65520.0, 1e6,    -1e6,  6e-8,  3e-8,
      2.9e-8, 1e-10, 0.1, 1.0 + 1.0 / 2048, 1.0 + 3.0 / 2048, 3.0e38,  3.4e38, 1e-40, -1e-45};
  std::uniform_real_distribution<double> mant(0.5, 1.0);
  std::uniform_int_distribution<int> ex(-30, 18);
  for (int k = 0; k < 150; ++k) xs.push_back((k % 2 ? -1 : 1) * std::ldexp(mant(rng), ex(rng)));
  // Exact ties between two halves / bfloat16s.
  xs.push_back(1.0 + 1.0 / 2048);  // between 1 and 1+2^-10: ties to even (1.0)
  xs.push_back(1.0 + 1.0 / 256);   // bfloat16 tie between 1 and 1+2^-7
  for (double x : xs) {
    EXPECT_EQ(gmap::io::detail::double_to_half(x), nearest_by_search(x, 5, 10)) << x;
    EXPECT_EQ(gmap::io::detail::double_to_bfloat16(x), nearest_by_search(x, 8, 7)) << x;
  }
  EXPECT_TRUE(std::isnan(gmap::io::detail::half_to_double(gmap::io::detail::double_to_half(NAN))));
  EXPECT_TRUE(
      std::isnan(gmap::io::detail::bfloat16_to_double(gmap::io::detail::double_to_bfloat16(NAN))));
  EXPECT_EQ(gmap::io::detail::half_to_double(gmap::io::detail::double_to_half(-INFINITY)),
            -INFINITY);
}

// ---------------------------------------------------------------- round trips

TEST(Safetensors, RoundTripEveryDtypeThroughAFile) {
  TensorMap m;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  auto random = [&](DType d, std::vector<std::int64_t> shape) {
    Tensor t;
    t.dtype = d;
    t.shape = shape;
    t.values.resize(std::size_t(t.numel()));
    for (auto& v : t.values) v = normal(rng);
    return t;
  };
  m["blocks.0.attn.qkv.weight"] = random(DType::F32, {6, 2});
  m["double"] = random(DType::F64, {3, 1, 2});
  m["half"] = random(DType::F16, {5});
  m["bf16"] = random(DType::BF16, {2, 2});
  m["scalar"] = random(DType::F64, {});
  m["empty"] = random(DType::F32, {0});
  m["bn.num_batches_tracked"] = Tensor{DType::I64, {}, {123456789012.0}};
  m["i32"] = Tensor{DType::I32, {3}, {-2147483648.0, 0.0, 2147483647.0}};
  m["i64"] = Tensor{DType::I64, {2}, {-9223372036854775808.0, -1.0}};
  m["u8"] = Tensor{DType::U8, {2}, {0.0, 255.0}};
  m["mask"] = Tensor{DType::BOOL, {3}, {1.0, 0.0, 1.0}};
  m["we\"ird \\ name \xc3\xa9\n"] = random(DType::F32, {1});
  const Metadata meta = {{"format", "pt"}, {"step", "17"}, {"quote\"", "line\nbreak"}};

  const fs::path dir = temp_dir();
  const fs::path path = dir / "roundtrip.safetensors";
  gmap::io::write_safetensors(path, m, meta);
  Metadata meta_back;
  TensorMap back = gmap::io::read_safetensors(path, &meta_back);
  EXPECT_EQ(meta_back, meta);
  ASSERT_EQ(back.size(), m.size());
  for (const auto& [name, t] : m) {
    const Tensor& b = back.at(name);
    EXPECT_EQ(b.dtype, t.dtype) << name;
    EXPECT_EQ(b.shape, t.shape) << name;
    ASSERT_EQ(b.values.size(), t.values.size()) << name;
    for (std::size_t k = 0; k < t.values.size(); ++k) {
      double want = t.values[k];  // what the dtype can hold, computed independently
      if (t.dtype == DType::F32) want = double(float(want));
      if (t.dtype == DType::F16) want = decode_by_definition(nearest_by_search(want, 5, 10), 5, 10);
      if (t.dtype == DType::BF16) want = decode_by_definition(nearest_by_search(want, 8, 7), 8, 7);
      EXPECT_EQ(b.values[k], want) << name << "[" << k << "]";
    }
  }
  // Layout facts from the specification: little-endian header length, JSON object, the data
  // buffer 8-byte aligned by space padding, total size = 8 + N + sum of tensor bytes.
  const Bytes bytes = gmap::io::serialize_safetensors(m, meta);
  std::uint64_t n = 0;
  for (int k = 7; k >= 0; --k) n = (n << 8) | bytes[std::size_t(k)];
  EXPECT_EQ(bytes[8], '{');
  EXPECT_EQ((8 + n) % 8, 0u);
  std::size_t data_bytes = 0;
  for (const auto& [name, t] : m) data_bytes += t.values.size() * gmap::io::dtype_size(t.dtype);
  EXPECT_EQ(bytes.size(), 8 + n + data_bytes);
  // No temporary file is left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir))
    files += e.path().filename() != "roundtrip.safetensors";
  EXPECT_EQ(files, 0);
  fs::remove_all(dir);
}

TEST(Safetensors, WriteReplacesAnExistingFileAndKeepsItOnFailure) {
  const fs::path dir = temp_dir();
  const fs::path path = dir / "w.safetensors";
  gmap::io::write_safetensors(path, {{"a", Tensor{DType::F32, {1}, {1.0}}}});
  gmap::io::write_safetensors(path, {{"b", Tensor{DType::F32, {1}, {2.0}}}});
  TensorMap back = gmap::io::read_safetensors(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back.at("b").values[0], 2.0);
  // A failing write (bad content) leaves the previous file untouched.
  EXPECT_THROW(gmap::io::write_safetensors(path, {{"c", Tensor{DType::F32, {2}, {1.0}}}}),
               gmap::invalid_argument);
  EXPECT_EQ(gmap::io::read_safetensors(path).count("b"), 1u);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- reader errors

TEST(SafetensorsErrors, FileErrorsNameTheFileAndTheProblem) {
  const fs::path dir = temp_dir();
  const fs::path missing = dir / "missing.safetensors";
  try {
    gmap::io::read_safetensors(missing);
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(
                  "[gmap] read_safetensors: cannot open '" + missing.string() + "'", 0),
              0u)
        << e.what();
  }
  const fs::path truncated = dir / "truncated.safetensors";
  Bytes good = gmap::io::serialize_safetensors({{"w", Tensor{DType::F32, {4}, {1, 2, 3, 4}}}});
  {
    std::ofstream out(truncated, std::ios::binary);
    out.write(reinterpret_cast<const char*>(good.data()), std::streamsize(good.size() - 3));
  }
  try {
    gmap::io::read_safetensors(truncated);
    FAIL();
  } catch (const gmap::runtime_error& e) {
    const std::string w = e.what();
    EXPECT_EQ(w.rfind("[gmap] read_safetensors: " + truncated.string() + ": ", 0), 0u) << w;
    EXPECT_NE(w.find("out of range"), std::string::npos) << w;
  }
  fs::remove_all(dir);
}

TEST(SafetensorsErrors, EveryMalformedHeaderIsRejected) {
  const Bytes f4 = {0, 0, 128, 63, 0, 0, 0, 64};  // two F32: 1, 2
  auto hdr = [&](const std::string& h, const Bytes& d) { return parse_error(make_file(h, d)); };
  std::vector<std::pair<std::string, std::string>> cases = {
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]})", f4), "bad JSON"},
      {hdr(R"([1,2])", f4), "bad JSON"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}} x)", f4), "bad JSON"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8],}})", f4), "bad JSON"},
      {hdr("{\"a\xff\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]}}", f4), "UTF-8"},
      {hdr("{\"a\":" + std::string(200, '[') + std::string(200, ']') + "}", {}), "nesting"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"a":{"dtype":"F32","shape":[0],"data_offsets":[8,8]}})",
           f4),
       "duplicate tensor name 'a'"},
      {hdr(R"({"a":{"dtype":"F8","shape":[2],"data_offsets":[0,8]}})", f4), "unknown dtype 'F8'"},
      {hdr(R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", f4), "size mismatch"},
      {hdr(R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16]}})", f4), "out of range"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})", f4), "out of range"},
      {hdr(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,0]}})", f4),
       "end before they begin"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
           f4),
       "overlapping"},
      {hdr(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", f4), "holes"},
      {hdr(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", f4), "trailing bytes"},
      {hdr(R"({"a":{"dtype":"F32","shape":[-2],"data_offsets":[0,8]}})", f4), "non-negative"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2.0],"data_offsets":[0,8]}})", f4), "non-negative"},
      {hdr(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,8]}})", f4),
       "overflows"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,18446744073709551616]}})", f4),
       "non-negative integers"},
      {hdr(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0]}})", f4), "[begin, end]"},
      {hdr(R"({"a":{"shape":[2],"data_offsets":[0,8]}})", f4), "dtype"},
      {hdr(R"({"a":{"dtype":"F32","data_offsets":[0,8]}})", f4), "shape"},
      {hdr(R"({"a":[1]})", f4), "not a JSON object"},
      {hdr(R"({"__metadata__":{"k":1}})", {}), "is not a string"},
      {hdr(R"({"__metadata__":[]})", {}), "\"__metadata__\" must be an object"},
      {hdr(R"({"__metadata__":{"k":"a","k":"b"}})", {}), "duplicate \"__metadata__\" key"},
      {hdr(R"({"__metadata__":{},"__metadata__":{}})", {}), "duplicate \"__metadata__\""},
      {hdr("", {}), "bad JSON"},
      {hdr(" {}", {}), "bad JSON"},
      {parse_error({1, 2, 3}), "truncated file"},
      {parse_error({255, 0, 0, 0, 0, 0, 0, 0, '{', '}'}),
       "truncated file: the header length is 255"},
      {parse_error({0, 0, 0, 0, 0, 0, 0, 128}), "truncated file"},
  };
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const auto& [message, want] = cases[k];
    EXPECT_EQ(message.rfind("[gmap] parse_safetensors: <memory>: ", 0), 0u) << k << ": " << message;
    EXPECT_NE(message.find(want), std::string::npos) << "case " << k << ": " << message;
  }
}

TEST(SafetensorsErrors, EveryTruncationOfAValidFileIsRejected) {
  TensorMap m = {{"a", Tensor{DType::F16, {3}, {1, 2, 3}}}, {"b", Tensor{DType::F64, {2}, {4, 5}}}};
  const Bytes good = gmap::io::serialize_safetensors(m);
  ASSERT_EQ(parse(good).size(), 2u);
  for (std::size_t n = 0; n < good.size(); ++n) {
    Bytes cut(good.begin(), good.begin() + std::ptrdiff_t(n));
    EXPECT_THROW(parse(cut), gmap::runtime_error) << n;
  }
}

// ---------------------------------------------------------------- writer errors

TEST(SafetensorsErrors, WriterRejectsInconsistentTensors) {
  auto msg = [](const TensorMap& m, const Metadata& meta = {}) -> std::string {
    try {
      gmap::io::serialize_safetensors(m, meta);
    } catch (const gmap::invalid_argument& e) {
      return e.what();
    }
    return "NO ERROR";
  };
  EXPECT_NE(msg({{"a", Tensor{DType::F32, {3}, {1, 2}}}}).find("holds 2 values"),
            std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::F32, {-1}, {}}}}).find("negative"), std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::I32, {1}, {0.5}}}}).find("cannot be stored as I32"),
            std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::U8, {1}, {256}}}}).find("U8"), std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::BOOL, {1}, {2}}}}).find("BOOL"), std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::I64, {1}, {NAN}}}}).find("I64"), std::string::npos);
  EXPECT_NE(msg({{"a", Tensor{DType::I64, {1}, {1.9e19}}}}).find("I64"), std::string::npos);
  EXPECT_NE(msg({{"__metadata__", Tensor{DType::F32, {1}, {1}}}}).find("invalid tensor name"),
            std::string::npos);
  EXPECT_NE(msg({{"\xff", Tensor{DType::F32, {1}, {1}}}}).find("invalid tensor name"),
            std::string::npos);
  EXPECT_NE(msg({}, {{"k", "\xc3"}}).find("UTF-8"), std::string::npos);
  const fs::path nowhere = temp_dir() / "no" / "such" / "folder" / "x.safetensors";
  try {
    gmap::io::write_safetensors(nowhere, {});
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("[gmap] write_safetensors: " + nowhere.string() + ": ", 0), 0u)
        << e.what();
  }
  fs::remove_all(temp_dir());
}

TEST(SafetensorsDtype, NamesAndSizes) {
  for (DType d : {DType::F16, DType::BF16, DType::F32, DType::F64, DType::I64, DType::I32,
                  DType::U8, DType::BOOL}) {
    ASSERT_TRUE(gmap::io::dtype_from_name(gmap::io::dtype_name(d)).has_value());
    EXPECT_EQ(*gmap::io::dtype_from_name(gmap::io::dtype_name(d)), d);
  }
  EXPECT_FALSE(gmap::io::dtype_from_name("f32").has_value());
  EXPECT_EQ(gmap::io::dtype_size(DType::BF16), 2u);
  EXPECT_EQ(gmap::io::dtype_size(DType::I64), 8u);
  EXPECT_EQ(gmap::io::dtype_size(DType::BOOL), 1u);
}

TEST(SafetensorsDtype, Int64ExtremesCanBeWrittenBack) {
  Bytes data;
  append<std::int64_t>(data, std::numeric_limits<std::int64_t>::max());
  append<std::int64_t>(data, std::numeric_limits<std::int64_t>::min());
  const Bytes file = make_file(R"({"n":{"dtype":"I64","shape":[2],"data_offsets":[0,16]}})", data);
  const TensorMap m = parse(file);
  EXPECT_EQ(m.at("n").values[0], 9223372036854775808.0);  // INT64_MAX rounds up to 2^63
  const Bytes again = gmap::io::serialize_safetensors(m);
  // The data buffer is the last 16 bytes: INT64_MAX (saturated) and INT64_MIN, exactly.
  EXPECT_TRUE(std::equal(data.begin(), data.end(), again.end() - 16));
}

TEST(SafetensorsErrors, LimitsAndFailedWrites) {
  // A header longer than the 100 MB limit is refused before it is parsed.
  Bytes huge(8 + gmap::io::detail::max_header_bytes + 1, std::uint8_t(' '));
  const std::uint64_t n = gmap::io::detail::max_header_bytes + 1;
  for (int k = 0; k < 8; ++k) huge[std::size_t(k)] = std::uint8_t(n >> (8 * k));
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::parse_safetensors(huge, nullptr, "big"); }, "parse_safetensors",
      "big: header length 100000001 exceeds the limit of 100000000 bytes");
  Bytes().swap(huge);
  // A shape whose product overflows 64 bits.
  gmap::test::expect_error<gmap::invalid_argument>(
      [&] {
        gmap::io::serialize_safetensors(
            {{"w", Tensor{DType::F32, {std::int64_t(1) << 40, std::int64_t(1) << 40}, {}}}});
      },
      "serialize_safetensors", "tensor 'w': shape overflows");
  // A write that fails (as on a full disk) or a rename onto a folder keeps what was there.
  const fs::path dir = temp_dir();
  const fs::path path = dir / "w.safetensors";
  gmap::io::write_safetensors(path, {{"a", Tensor{DType::F32, {1}, {1.0}}}});
  {
    gmap::test::FileSizeLimit limit(4096);
    gmap::test::expect_error<gmap::runtime_error>(
        [&] {
          gmap::io::write_safetensors(
              path, {{"b", Tensor{DType::F32, {1 << 16}, std::vector<double>(1 << 16, 2.0)}}});
        },
        "write_safetensors", path.string() + ": writing the temporary file failed (disk full?)");
  }
  EXPECT_EQ(gmap::io::read_safetensors(path).count("a"), 1u);
  fs::create_directories(dir / "d.safetensors" / "inside");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] {
        gmap::io::write_safetensors(dir / "d.safetensors", {{"a", Tensor{DType::F32, {1}, {1.0}}}});
      },
      "write_safetensors", (dir / "d.safetensors").string() + ": cannot rename '");
  EXPECT_TRUE(fs::is_directory(dir / "d.safetensors" / "inside"));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 2u);  // no temporary left behind
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_safetensors(dir); },
                                                "read_safetensors", "is a folder, not a file");
  fs::remove_all(dir);
}

TEST(Tensor, MatrixViewChecksRankAndCount) {
  const Tensor ok{DType::F32, {2, 3, 1}, {1, 2, 3, 4, 5, 6}};
  const auto m = ok.matrix<double>();
  EXPECT_EQ(m.rows(), 2);
  EXPECT_EQ(m(1, 2), 6.0);
  gmap::test::expect_error<gmap::runtime_error>(
      [&] {
        Tensor{DType::F32, {1, 2, 3}, {1, 2, 3, 4, 5, 6}}.matrix<float>();
      },
      "Tensor::matrix", "a tensor of rank 3 cannot be viewed as a matrix");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] {
        Tensor{DType::F32, {2, 2}, {1, 2, 3}}.matrix<float>();
      },
      "Tensor::matrix", "holds 3 values but its shape needs 4");
}
