find_package(GTest REQUIRED)

# gmap_add_test(<name> <source> [LIBS <targets...>] [ARGS <args...>])
# One executable per header (STYLE R10); the test links gmap_test_main and runs from the source tree
# root so it can find ../shared/data and data/.
# gtest_main.cpp instead of GTest::gtest_main: all-skipped binaries exit 77 (ctest: Skipped), and
# under CI=true a skip fails (see the file).
add_library(gmap_test_main STATIC gtest_main.cpp)
target_link_libraries(gmap_test_main PUBLIC GTest::gtest)

# UNSANITIZED marks a test that cannot run in a sanitized build (it replaces malloc, or needs
# libtorch, which the sanitized trees leave out): GMAP_SANITIZED builds leave it out, and a tree
# that skips the sanitized areas (GMAP_SKIP_SANITIZED_AREAS, below) keeps it.
function(gmap_add_test name source)
  cmake_parse_arguments(T "UNSANITIZED" "" "LIBS;ARGS;LABELS" ${ARGN})
  set(_run ON)
  if((GMAP_SANITIZED AND T_UNSANITIZED) OR (GMAP_ONLY_UNSANITIZED AND NOT T_UNSANITIZED))
    set(_run OFF)  # the target exists (callers set its options) but is neither built nor run
  endif()
  if(_run)
    add_executable(${name} ${source})
  else()
    add_executable(${name} EXCLUDE_FROM_ALL ${source})
  endif()
  target_link_libraries(${name} PRIVATE gmap::gmap GTest::gtest gmap_test_main ${T_LIBS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  # Tests compile at -O2 in Release (CMake's -O3 is kept for the library's users, the tools, the
  # examples and the benchmarks): 10-18 % less compile time for CI (measured on geometry/knn.cpp
  # and loss/joint_axis.cpp), and no test measures speed.
  target_compile_options(${name} PRIVATE -Wall -Wextra $<$<CONFIG:Release>:-O2>)
  # GMAP_ASSERT_THROWS turns GMAP_ASSERT into a throw so precondition checks are testable.
  target_compile_definitions(${name} PRIVATE GMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GMAP_ASSERT_THROWS=1)
  if(NOT _run)
    return()
  endif()
  add_test(NAME ${name} COMMAND ${name} ${T_ARGS} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
  if(T_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

# Each area owns its folder; a folder without a CMakeLists.txt is skipped.
# GMAP_TEST_AREAS picks a subset (scripts/test_sanitizers.sh builds the cheaper areas under
# ASan + UBSan, and the concurrency tests under TSan).
set(GMAP_TEST_AREAS core backend testing geometry io nn model loss metrics kinematics collision
    scene pipeline concurrency apps examples fuzz package style CACHE STRING "Test areas to build")
# GMAP_SKIP_SANITIZED_AREAS (scripts/test.sh sets it beside its sanitized trees, so that CI builds
# each unit test once): the areas of GMAP_SANITIZED_AREAS run in the ASan + UBSan tree, and this
# tree builds only their UNSANITIZED tests.
option(GMAP_SKIP_SANITIZED_AREAS "Leave out the tests the sanitized tree runs" OFF)
set(GMAP_SANITIZED_AREAS "" CACHE STRING "Areas a sanitized tree beside this one runs")
foreach(area IN LISTS GMAP_TEST_AREAS)
  if(area STREQUAL "package" OR area STREQUAL "style")
    continue()  # added below
  endif()
  set(GMAP_ONLY_UNSANITIZED OFF)
  if(GMAP_SKIP_SANITIZED_AREAS AND area IN_LIST GMAP_SANITIZED_AREAS)
    set(GMAP_ONLY_UNSANITIZED ON)
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
if("package" IN_LIST GMAP_TEST_AREAS)
  add_subdirectory(package)
endif()

# Style: every C++ file is clang-formatted (.clang-format at the root; STYLE R2).
find_program(GMAP_CLANG_FORMAT NAMES clang-format clang-format-14)
if(GMAP_CLANG_FORMAT AND EXISTS ${PROJECT_SOURCE_DIR}/.git AND "style" IN_LIST GMAP_TEST_AREAS)
  add_test(NAME style_clang_format
    COMMAND sh -c "git ls-files '*.hpp' '*.cpp' | xargs '${GMAP_CLANG_FORMAT}' --dry-run -Werror"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()
