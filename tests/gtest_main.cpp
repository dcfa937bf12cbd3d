// The main() of every gmap test binary (instead of gtest_main), so that a skip can never pass
// for a success:
//  - a binary whose tests were all skipped exits with 77, which ctest reports as "Skipped"
//    (SKIP_RETURN_CODE, set by gmap_add_test);
//  - every skip is listed at the end of the output with its reason;
//  - under CI (environment CI=true) a skip fails the binary, unless its reason starts with
//    "hardware:" (a CPU feature this machine lacks) and at least one other test of the binary
//    ran: CI installs every dependency and has ../shared/data, so a missing one is an error.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  const int rc = RUN_ALL_TESTS();
  const testing::UnitTest& u = *testing::UnitTest::GetInstance();
  const char* ci_env = std::getenv("CI");
  const bool ci = ci_env != nullptr && std::string(ci_env) == "true";
  std::vector<std::string> skips;
  bool all_hardware = true;
  for (int i = 0; i < u.total_test_suite_count(); ++i) {
    const testing::TestSuite& s = *u.GetTestSuite(i);
    for (int j = 0; j < s.total_test_count(); ++j) {
      const testing::TestInfo& t = *s.GetTestInfo(j);
      if (!t.should_run() || !t.result()->Skipped()) continue;
      std::string why;
      for (int k = 0; k < t.result()->total_part_count(); ++k)
        if (t.result()->GetTestPartResult(k).skipped())
          why = t.result()->GetTestPartResult(k).message();
      all_hardware = all_hardware && why.rfind("hardware:", 0) == 0;
      skips.push_back(std::string(s.name()) + "." + t.name() + ": " + why);
    }
  }
  if (rc != 0 || skips.empty()) return rc;
  std::fprintf(stderr, "gmap: %zu test(s) skipped:\n", skips.size());
  for (const auto& s : skips) std::fprintf(stderr, "  %s\n", s.c_str());
  const bool none_ran = u.successful_test_count() == 0;
  if (ci && (!all_hardware || none_ran)) {
    std::fprintf(stderr,
                 "gmap: FAIL: CI=true and tests were skipped (%s); CI must run them: install "
                 "the dependencies (scripts/install_deps.sh) and provide ../shared/data\n",
                 none_ran ? "none ran" : "for a reason other than missing hardware");
    return 1;
  }
  return none_ran ? 77 : 0;
}
