// Tests for gmap/nn/state_dict.hpp with plain parameter blocks: round trips, PyTorch shape
// equivalences, strict and lenient reports naming every problem, and the error paths.
#include "gmap/nn/state_dict.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "error_check.hpp"
#include "gmap/io/safetensors.hpp"

// Compile every public template for both scalars (STYLE R10).
template gmap::nn::LoadReport gmap::nn::load_state_dict<float>(
    std::vector<gmap::nn::Parameter<float>>&, const gmap::io::TensorMap&, gmap::nn::LoadMode,
    const std::string&);
template gmap::nn::LoadReport gmap::nn::load_state_dict<double>(
    std::vector<gmap::nn::Parameter<double>>&, const gmap::io::TensorMap&, gmap::nn::LoadMode,
    const std::string&);
template gmap::io::TensorMap gmap::nn::state_dict<float>(
    const std::vector<gmap::nn::Parameter<float>>&, gmap::io::DType, const std::string&);
template gmap::io::TensorMap gmap::nn::state_dict<double>(
    const std::vector<gmap::nn::Parameter<double>>&, gmap::io::DType, const std::string&);

namespace {

using gmap::io::DType;
using gmap::io::Tensor;
using gmap::io::TensorMap;
using gmap::nn::LoadMode;

// A little "model": owns the storage of a few parameters with PyTorch names and shapes.
template <class Scalar>
struct Model {
  struct Entry {
    std::string name;
    std::vector<std::int64_t> shape;
    Eigen::Index rows, cols;
    bool trainable;
  };
  std::vector<Entry> entries = {{"blocks.0.attn.qkv.weight", {6, 2}, 6, 2, true},
                                {"blocks.0.attn.qkv.bias", {6}, 1, 6, true},
                                {"encoder.conv.weight", {4, 3, 1}, 4, 3, true},
                                {"bn.running_mean", {4}, 1, 4, false},
                                {"bn.num_batches_tracked", {}, 1, 1, false}};
  std::vector<gmap::RowMatrix<Scalar>> values, grads;
  explicit Model(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n;
    for (const auto& e : entries) {
      values.emplace_back(e.rows, e.cols);
      for (Eigen::Index k = 0; k < values.back().size(); ++k)
        values.back().data()[k] = Scalar(n(rng));
      grads.emplace_back(
          gmap::RowMatrix<Scalar>::Zero(e.trainable ? e.rows : 0, e.trainable ? e.cols : 0));
    }
    values[4](0, 0) = Scalar(42);  // a counter
  }
  std::vector<gmap::nn::Parameter<Scalar>> parameters() {
    std::vector<gmap::nn::Parameter<Scalar>> p;
    for (std::size_t i = 0; i < entries.size(); ++i)
      p.push_back({entries[i].name,
                   {values[i].data(), values[i].rows(), values[i].cols()},
                   {grads[i].data(), grads[i].rows(), grads[i].cols()},
                   entries[i].shape,
                   entries[i].trainable});
    return p;
  }
};

template <class T>
class StateDictTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(StateDictTest, Scalars);

TYPED_TEST(StateDictTest, RoundTripThroughASafetensorsFile) {
  using Scalar = TypeParam;
  Model<Scalar> a(1), b(2);
  auto pa = a.parameters();
  const TensorMap sd = gmap::nn::state_dict(pa, sizeof(Scalar) == 8 ? DType::F64 : DType::F32);
  ASSERT_EQ(sd.size(), 5u);
  EXPECT_EQ(sd.at("encoder.conv.weight").shape, (std::vector<std::int64_t>{4, 3, 1}));
  EXPECT_EQ(sd.at("bn.num_batches_tracked").dtype, DType::I64);
  EXPECT_EQ(sd.at("bn.num_batches_tracked").values[0], 42.0);
  // Values in row-major order, as PyTorch's contiguous tensors hold them.
  EXPECT_EQ(sd.at("blocks.0.attn.qkv.weight").values[3], double(a.values[0](1, 1)));

  const auto path = std::filesystem::temp_directory_path() /
                    ("gmap_state_dict_" + std::to_string(::getpid()) + ".safetensors");
  gmap::io::write_safetensors(path, sd);
  auto pb = b.parameters();
  const auto report = gmap::nn::load_state_dict(pb, gmap::io::read_safetensors(path));
  std::filesystem::remove(path);
  EXPECT_TRUE(report.ok());
  EXPECT_EQ(report.loaded.size(), 5u);
  EXPECT_EQ(report.to_string(), "all parameters loaded");
  for (std::size_t i = 0; i < a.values.size(); ++i) EXPECT_EQ(a.values[i], b.values[i]) << i;
}

TYPED_TEST(StateDictTest, PrefixAndPyTorchShapeEquivalences) {
  using Scalar = TypeParam;
  Model<Scalar> a(3), b(4);
  auto pa = a.parameters();
  TensorMap sd = gmap::nn::state_dict(pa, DType::F32, "module.");
  EXPECT_TRUE(sd.count("module.bn.running_mean"));
  // A Conv1d weight saved as (4, 3) instead of (4, 3, 1), a 0-d counter saved as (1,): both fit.
  sd["module.encoder.conv.weight"].shape = {4, 3};
  sd["module.bn.num_batches_tracked"].shape = {1};
  sd["other.weight"] = Tensor{DType::F32, {1}, {0.0}};  // outside the prefix: ignored
  auto pb = b.parameters();
  const auto report = gmap::nn::load_state_dict(pb, sd, LoadMode::Strict, "module.");
  EXPECT_TRUE(report.ok()) << report.to_string();
  for (std::size_t i = 0; i < a.values.size(); ++i)
    EXPECT_TRUE(a.values[i].isApprox(b.values[i])) << i;  // through F32
}

TYPED_TEST(StateDictTest, StrictModeListsEveryProblemAndAssignsNothing) {
  using Scalar = TypeParam;
  Model<Scalar> a(5), b(6);
  auto pa = a.parameters();
  TensorMap sd = gmap::nn::state_dict(pa);
  sd.erase("blocks.0.attn.qkv.bias");
  sd.erase("bn.running_mean");
  sd["blocks.0.attn.qkv.weight"].shape = {2, 6};  // transposed: same count, wrong shape
  sd["encoder.conv.weight"] = Tensor{DType::F32, {4, 4, 1}, std::vector<double>(16, 1.0)};
  sd["head.fc.weight"] = Tensor{DType::F32, {1}, {1.0}};
  auto pb = b.parameters();
  const auto before = b.values;
  try {
    gmap::nn::load_state_dict(pb, sd);
    FAIL() << "strict load accepted a bad state_dict";
  } catch (const gmap::runtime_error& e) {
    const std::string w = e.what();
    EXPECT_EQ(w.rfind("[gmap] load_state_dict: ", 0), 0u) << w;
    for (const char* name :
         {"missing (2): blocks.0.attn.qkv.bias bn.running_mean", "unexpected (1): head.fc.weight",
          "blocks.0.attn.qkv.weight expected (6, 2) found (2, 6)",
          "encoder.conv.weight expected (4, 3, 1) found (4, 4, 1)"})
      EXPECT_NE(w.find(name), std::string::npos) << name << " not in: " << w;
  }
  for (std::size_t i = 0; i < b.values.size(); ++i) EXPECT_EQ(b.values[i], before[i]) << i;

  // Lenient: the same report, and what fits is assigned.
  const auto report = gmap::nn::load_state_dict(pb, sd, LoadMode::Lenient);
  EXPECT_FALSE(report.ok());
  EXPECT_EQ(report.missing,
            (std::vector<std::string>{"blocks.0.attn.qkv.bias", "bn.running_mean"}));
  EXPECT_EQ(report.unexpected, (std::vector<std::string>{"head.fc.weight"}));
  ASSERT_EQ(report.mismatched.size(), 2u);
  EXPECT_EQ(report.mismatched[0].name, "blocks.0.attn.qkv.weight");
  EXPECT_EQ(report.mismatched[1].found, (std::vector<std::int64_t>{4, 4, 1}));
  EXPECT_EQ(report.loaded, (std::vector<std::string>{"bn.num_batches_tracked"}));
  EXPECT_EQ(b.values[4](0, 0), Scalar(42));
  EXPECT_EQ(b.values[0], before[0]);  // mis-shaped: left alone
}

TYPED_TEST(StateDictTest, InvalidParameterSets) {
  using Scalar = TypeParam;
  Model<Scalar> a(7);
  auto p = a.parameters();
  p[1].name = p[0].name;
  using gmap::test::expect_error;
  const std::string twice =
      "two parameters are named 'blocks.0.attn.qkv.weight'; names must be unique";
  expect_error([&] { gmap::nn::load_state_dict(p, {}); }, "load_state_dict", twice);
  expect_error([&] { gmap::nn::state_dict(p); }, "state_dict", twice);
  expect_error([&] { gmap::nn::state_dict(p, gmap::io::DType::F32, "m."); }, "state_dict",
               "two parameters are named 'm.blocks.0.attn.qkv.weight'");
  p = a.parameters();
  p[2].shape = {4, 4, 1};
  const std::string count =
      "parameter 'encoder.conv.weight' holds 12 values but its shape needs 16";
  expect_error([&] { gmap::nn::load_state_dict(p, {}); }, "load_state_dict", count);
  expect_error([&] { gmap::nn::state_dict(p); }, "state_dict", count);
}

}  // namespace
