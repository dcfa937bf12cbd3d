// Shared by the end-to-end tests of the gmap tool (tests/apps/gmap_tool.cpp, gmap_plan.cpp): run
// a binary, read its files, one procedural microwave sample made by gmap-data, perception.json's
// parts. Define GMAP_TOOL_TEST_ROOT (a folder name prefix) before including.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include "gmap/io/dataset.hpp"
#include "gmap/io/detail/json.hpp"
#include "gmap/io/npy.hpp"

namespace gmap::test::tool {

namespace fs = std::filesystem;
namespace json = gmap::detail::json;

inline const fs::path kRoot =
    fs::temp_directory_path() / (GMAP_TOOL_TEST_ROOT + std::to_string(::getpid()));

/// Removes kRoot when the test binary ends.
class RemoveRoot : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(kRoot, ec);
  }
};
inline const bool kRootRemoved = (::testing::AddGlobalTestEnvironment(new RemoveRoot), true);

inline int run(const std::string& exe, const std::string& args, const fs::path& log) {
  const std::string cmd = "\"" + exe + "\" " + args + " >\"" + log.string() + "\" 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

inline int perceive(const std::string& args, const fs::path& out) {
  return run(GMAP_TOOL_EXE, "perceive " + args + " --out \"" + out.string() + "\"",
             kRoot / "log.txt");
}

inline std::vector<std::int64_t> labels_of(const fs::path& out) {
  return gmap::io::read_npy(out / "labels.npy").values<std::int64_t>();
}

/// One procedural microwave sample made by gmap-data (2048 points of a 640×480 render).
inline const gmap::io::SampleRecord& sample() {
  static const gmap::io::SampleRecord r = [] {
    fs::create_directories(kRoot);
    const fs::path d = kRoot / "data";
    EXPECT_EQ(run(GMAP_DATA_EXE,
                  "generate --categories microwave --instances 1 --states 1 --points 2048 --seed "
                  "3 --quiet --out \"" +
                      d.string() + "\"",
                  kRoot / "data.log"),
              0)
        << slurp(kRoot / "data.log");
    return gmap::io::read_sample(d / "microwave_0000_00");
  }();
  return r;
}

struct Part {
  int label;
  std::string type;
  Eigen::Vector3d axis, origin;
  double state, range;
};

inline Eigen::Vector3d vec3_of(const json::Value& a) {
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) a.array.at(std::size_t(k)).as_double(v[k]);
  return v;
}

inline Part part_of(const json::Value& p) {
  Part q;
  double x = 0;
  p.find("label")->as_double(x);
  q.label = int(x);
  q.type = p.find("type")->text;
  q.axis = vec3_of(*p.find("axis"));
  q.origin = vec3_of(*p.find("origin"));
  p.find("state")->as_double(q.state);
  p.find("range")->as_double(q.range);
  return q;
}

inline std::vector<Part> parts_of(const fs::path& out) {
  const json::Value root = json::parse(slurp(out / "perception.json"));
  std::vector<Part> v;
  for (const json::Value& p : root.find("parts")->array) v.push_back(part_of(p));
  return v;
}

}  // namespace gmap::test::tool
