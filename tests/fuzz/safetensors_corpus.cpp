// Replays the fuzz corpus (tests/fuzz/corpus/) through the safetensors parser with the regular
// compiler, so CI exercises every input the fuzzer keeps. valid_* files must parse and survive
// a serialize/parse round trip; bad_* files must be rejected with gmap::runtime_error; any other
// file may do either, but nothing else (no other exception type, no crash).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "gmap/io/safetensors.hpp"

namespace fs = std::filesystem;

namespace {

std::vector<std::uint8_t> read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

bool same(const gmap::io::TensorMap& a, const gmap::io::TensorMap& b) {
  if (a.size() != b.size()) return false;
  for (const auto& [name, t] : a) {
    auto it = b.find(name);
    if (it == b.end() || it->second.dtype != t.dtype || it->second.shape != t.shape ||
        it->second.values.size() != t.values.size())
      return false;
    for (std::size_t k = 0; k < t.values.size(); ++k)
      if (t.values[k] != it->second.values[k] &&
          !(std::isnan(t.values[k]) && std::isnan(it->second.values[k])))
        return false;
  }
  return true;
}

}  // namespace

TEST(SafetensorsCorpus, EveryInputIsHandled) {
  const fs::path dir = fs::path(GMAP_SOURCE_DIR) / "tests" / "fuzz" / "corpus";
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 10u);
  int valid = 0, bad = 0;
  for (const auto& f : files) {
    SCOPED_TRACE(f.filename().string());
    const auto bytes = read(f);
    const std::string name = f.filename().string();
    try {
      gmap::io::Metadata meta, meta2;
      const auto map = gmap::io::parse_safetensors(bytes, &meta, name);
      EXPECT_NE(name.rfind("bad_", 0), 0u) << "a bad_ input was accepted";
      const auto again =
          gmap::io::parse_safetensors(gmap::io::serialize_safetensors(map, meta), &meta2);
      EXPECT_TRUE(same(map, again));
      EXPECT_EQ(meta, meta2);
      valid += name.rfind("valid_", 0) == 0;
    } catch (const gmap::runtime_error& e) {
      EXPECT_NE(name.rfind("valid_", 0), 0u) << "a valid_ input was rejected: " << e.what();
      EXPECT_EQ(std::string(e.what()).rfind("[gmap] parse_safetensors: " + name + ": ", 0), 0u)
          << e.what();
      bad += name.rfind("bad_", 0) == 0;
    }
  }
  EXPECT_GT(valid, 0);
  EXPECT_GT(bad, 0);
}
