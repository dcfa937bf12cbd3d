// Replays a fuzz target's inputs as an ordinary test, with the regular compiler:
//   test_fuzz_<name>_corpus DIR_OR_FILE... [--real DIR_OR_FILE...]
// Every regular file under the committed seed folders is fed to gmap_fuzz_one: a file named
// valid_* must be accepted, bad_* refused (with the parser's documented error), any other file
// may be either; a property violation aborts. After --real come real files read in place (e.g.
// ../shared/data, whose terms forbid copying them into the repository): they must be accepted,
// except those named by --refused=SUFFIX (known-bad real files), which must be refused.
// The run fails if the seed folders hold fewer than 5 inputs, or if a --real path is missing
// while CI=true (outside CI it is reported and skipped).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz/fuzz_target.hpp"

namespace fs = std::filesystem;

namespace {

std::vector<fs::path> files_under(const fs::path& p, const std::string& ext) {
  std::vector<fs::path> out;
  if (fs::is_regular_file(p)) return {p};
  if (!fs::is_directory(p)) return out;
  for (const auto& e : fs::recursive_directory_iterator(p))
    if (e.is_regular_file() && (ext.empty() || e.path().extension() == ext))
      out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

int feed(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return gmap_fuzz_one(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}

}  // namespace

int main(int argc, char** argv) {
  const bool ci = std::getenv("CI") != nullptr && std::string(std::getenv("CI")) == "true";
  bool real = false;
  std::string real_ext;
  std::vector<std::string> known_bad;
  int seeds = 0, accepted = 0, refused = 0, real_files = 0, failures = 0;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--real") {
      real = true;
      continue;
    }
    if (arg.rfind("--refused=", 0) == 0) {  // a real file (path suffix) that must be refused
      known_bad.push_back(arg.substr(10));
      continue;
    }
    if (arg.rfind("--ext=", 0) == 0) {  // only files with this extension under later --real dirs
      real_ext = arg.substr(6);
      continue;
    }
    if (!fs::exists(arg)) {
      std::fprintf(stderr, "%s: '%s' does not exist%s\n", argv[0], arg.c_str(),
                   real && !ci ? " (real data missing; skipped outside CI)" : "");
      if (!real || ci) ++failures;
      continue;
    }
    for (const fs::path& f : files_under(arg, real ? real_ext : "")) {
      const std::string name = f.filename().string();
      const int ok = feed(f);
      (ok ? accepted : refused)++;
      if (real) {
        ++real_files;
        const std::string path = f.string();
        bool bad = false;
        for (const auto& b : known_bad)
          bad = bad ||
                (path.size() >= b.size() && path.compare(path.size() - b.size(), b.size(), b) == 0);
        if (ok == bad) {
          std::fprintf(stderr, "FAIL: real file %s was %s\n", f.c_str(),
                       bad ? "accepted (it is listed as --refused)" : "refused");
          ++failures;
        }
        continue;
      }
      ++seeds;
      if (name.rfind("valid_", 0) == 0 && !ok) {
        std::fprintf(stderr, "FAIL: %s was refused\n", f.c_str());
        ++failures;
      }
      if (name.rfind("bad_", 0) == 0 && ok) {
        std::fprintf(stderr, "FAIL: %s was accepted\n", f.c_str());
        ++failures;
      }
    }
  }
  std::printf("%d seed inputs, %d real files: %d accepted, %d refused, %d failures\n", seeds,
              real_files, accepted, refused, failures);
  if (seeds < 5) {
    std::fprintf(stderr, "FAIL: fewer than 5 seed inputs; is the corpus folder right?\n");
    return 1;
  }
  return failures == 0 ? 0 : 1;
}
