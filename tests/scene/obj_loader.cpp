#include "gmap/scene/obj_loader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <type_traits>

template <class T>
class ObjLoaderTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ObjLoaderTest, Scalars);

template <class F>
std::string runtime_error_of(F&& f) {
  try {
    f();
  } catch (const gmap::runtime_error& e) {
    return e.what();
  }
  return "";
}

static const char* kObj = R"(# a comment
mtllib missing.mtl
o thing
v 0 0 0
v 1 0 0
v 1 1 0   # trailing comment
v 0 1 0
v +0.5 0.5 -1.0e-1
vt 0 0
vn 0 0 1
usemtl none
f 1/1/1 2/1/1 3/1/1 4/1/1
g second
f -1//1 1//1 2//1
f 5 3 4
)";

TYPED_TEST(ObjLoaderTest, MinimalReaderParsesRecords) {
  using S = TypeParam;
  const auto m = gmap::scene::read_obj_minimal<S>(kObj, "mem.obj");
  ASSERT_EQ(m.V.rows(), 5);
  EXPECT_EQ(m.V.row(2), (Eigen::Matrix<S, 1, 3>(1, 1, 0)));
  EXPECT_EQ(m.V.row(4), (Eigen::Matrix<S, 1, 3>(S(0.5), S(0.5), S(-0.1))));
  ASSERT_EQ(m.F.rows(), 4);  // the quad fans into two triangles
  EXPECT_EQ(m.F.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(m.F.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(m.F.row(2), Eigen::RowVector3i(4, 0, 1));  // -1 is the latest vertex
  EXPECT_EQ(m.F.row(3), Eigen::RowVector3i(4, 2, 3));
}

TYPED_TEST(ObjLoaderTest, MinimalReaderRefusesMalformedRecords) {
  using S = TypeParam;
  const std::pair<const char*, const char*> cases[] = {
      {"v 0 0 z\n", "mem.obj:1: vertex coordinate \"z\""},
      {"v 0 0\n", "vertex coordinate \"\""},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "mem.obj:4: face index 4 refers to no vertex"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "not a non-zero integer"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x/1\n", "not a non-zero integer"},
      {"v 0 0 0\nv 1 0 0\nf 1 2\n", "a face has 2 vertices"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", "face index -4"},
      {"v inf 0 0\n", "not a finite number"},
      {std::is_same_v<S, float> ? "v 1e300 0 0\n" : "v 1e999 0 0\n", "not a finite number"},
  };
  for (const auto& [text, want] : cases) {
    const std::string e =
        runtime_error_of([&] { gmap::scene::read_obj_minimal<S>(text, "mem.obj"); });
    EXPECT_NE(e.find(want), std::string::npos) << e << "\n  wants: " << want;
    EXPECT_EQ(e.rfind("[gmap] scene::read_obj_minimal: mem.obj:", 0), 0u) << e;
  }
}

TYPED_TEST(ObjLoaderTest, LoadObjFromFile) {
  using S = TypeParam;
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "gmap_test_obj_loader";
  fs::create_directories(dir);
  const fs::path p = dir / "quad.obj";
  { std::ofstream(p) << kObj; }
  const auto m = gmap::scene::load_obj<S>(p.string());
  const auto ref = gmap::scene::read_obj_minimal<S>(kObj, "mem.obj");
  ASSERT_EQ(m.V.rows(), ref.V.rows());
  // tinyobjloader parses in float: allow float rounding on coordinates of order 1.
  EXPECT_LT((m.V - ref.V).cwiseAbs().maxCoeff(), S(2) * gmap::tol<float>::eps());
  ASSERT_EQ(m.F.rows(), 4);
  // tinyobjloader may split the quad along either diagonal: compare the triangle areas' sum and
  // the triangles that are triangles in the file exactly.
  EXPECT_EQ(m.F.row(2), ref.F.row(2));
  EXPECT_EQ(m.F.row(3), ref.F.row(3));
  auto area = [&](const gmap::scene::TriangleMesh<S>& t, int f) {
    const Eigen::Matrix<S, 3, 1> a = t.V.row(t.F(f, 0)), b = t.V.row(t.F(f, 1)),
                                 c = t.V.row(t.F(f, 2));
    return S(0.5) * (b - a).cross(c - a).norm();
  };
  EXPECT_NEAR(area(m, 0) + area(m, 1), S(1), 4 * gmap::tol<S>::eps());
  const std::string e =
      runtime_error_of([&] { gmap::scene::load_obj<S>((dir / "no.obj").string()); });
  EXPECT_NE(e.find("cannot open '" + (dir / "no.obj").string() + "'"), std::string::npos) << e;
  fs::remove_all(dir);
}

// On the shared PartNet-Mobility meshes, tinyobjloader (when built with it) and the minimal
// reader agree vertex for vertex and face for face.
TYPED_TEST(ObjLoaderTest, AgreesWithMinimalReaderOnRealMeshes) {
  using S = TypeParam;
  namespace fs = std::filesystem;
  const fs::path dir = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility/101613/textured_objs";
  if (!fs::exists(dir)) GTEST_SKIP() << "shared data not present";
  if (!gmap::scene::obj_loader_uses_tinyobjloader())
    std::cout << "[ note ] built without tinyobjloader: load_obj is the minimal reader\n";
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".obj") continue;
    const std::string path = entry.path().string();
    const auto m = gmap::scene::load_obj<S>(path);
    const auto ref = gmap::scene::read_obj_minimal<S>(gmap::scene::read_text_file(path), path);
    ASSERT_EQ(m.V.rows(), ref.V.rows()) << path;
    ASSERT_EQ(m.F.rows(), ref.F.rows()) << path;
    EXPECT_GT(m.F.rows(), 0) << path;
    // tinyobjloader parses in float: allow float rounding on coordinates of order 1.
    EXPECT_LT((m.V - ref.V).cwiseAbs().maxCoeff(), S(4) * gmap::tol<float>::eps()) << path;
    EXPECT_EQ(m.F, ref.F) << path;
    ++files;
  }
  EXPECT_GT(files, 0);
}

// Robustness: seeded mutations of OBJ text either parse into a valid mesh or are refused with
// gmap::runtime_error.
// load_obj's refusals, from small files in a temporary folder: with tinyobjloader its own parse
// error and gmap's checks of what tinyobjloader returns; without it, the minimal reader's.
// (tinyobjloader 2.0 triangulates every face it keeps, so load_obj's "has <n> vertices after
// triangulation" cannot be reached with it.)
TYPED_TEST(ObjLoaderTest, LoadObjRefusesBadFiles) {
  using S = TypeParam;
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "gmap_test_obj_loader_bad";
  fs::create_directories(dir);
  // Both builds check the v and f records with the strict reader first (tinyobjloader reads a
  // NaN or unparsable coordinate as 0 and drops bad faces with a warning only), so every case is
  // refused with its line, under load_obj's name.
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  struct Case {
    std::string name, text, what;
  };
  const Case cases[] = {
      {"zero_index", tri + "f 1 2 0\n", ":4: face index \"0\" is not a non-zero integer"},
      {"overflow", "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n",
       ":2: vertex coordinate \"1e999\" is not a finite number"},
      {"nan", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
       ":2: vertex coordinate \"nan\" is not a finite number"},
      {"word", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n",
       ":2: vertex coordinate \"zero\" is not a finite number"},
      {"index_high", tri + "f 1 2 9\n", ":4: face index 9 refers to no vertex (3 so far)"},
      {"quad_index_high", tri + "v 1 1 0\nf 1 2 4 9\n",
       ":5: face index 9 refers to no vertex (4 so far)"},
      {"index_low", tri + "f -9 1 2\n", ":4: face index -9 refers to no vertex (3 so far)"},
      {"two_vertices", tri + "f 1 2\n", ":4: a face has 2 vertices; faces need at least 3"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path p = dir / (c.name + ".obj");
    { std::ofstream(p) << c.text; }
    const std::string e = runtime_error_of([&] { gmap::scene::load_obj<S>(p.string()); });
    const std::string prefix = "[gmap] scene::load_obj: " + p.string() + c.what;
    EXPECT_EQ(e.rfind(prefix, 0), 0u) << e << "\n  wants: " << prefix;
  }
  fs::remove_all(dir);
}

TYPED_TEST(ObjLoaderTest, MutatedTextParsesOrThrowsRuntimeError) {
  using S = TypeParam;
  std::mt19937 rng(99);
  const std::string text = kObj;
  const char alphabet[] = "vf /-+.0123456789e#\n";
  int refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string t = text;
    for (int k = 0; k < 2; ++k)
      t[std::uniform_int_distribution<std::size_t>(0, t.size() - 1)(rng)] =
          alphabet[std::uniform_int_distribution<std::size_t>(0, sizeof(alphabet) - 2)(rng)];
    try {
      const auto m = gmap::scene::read_obj_minimal<S>(t, "m.obj");
      if (m.F.size() > 0) {
        EXPECT_GE(m.F.minCoeff(), 0);
        EXPECT_LT(m.F.maxCoeff(), m.V.rows());
      }
      EXPECT_TRUE(m.V.allFinite());
    } catch (const gmap::runtime_error&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
}
