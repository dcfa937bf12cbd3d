// Tests for gmap/nn/training_state.hpp: an interrupted-and-resumed run must equal the
// uninterrupted one bit for bit; bad files give errors naming the file and leave state alone.
#include "gmap/nn/training_state.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "error_check.hpp"

// Compile every public template for both scalars (STYLE R10).
template void gmap::nn::save_training_state<float>(const std::filesystem::path&,
                                                   const std::vector<gmap::nn::Parameter<float>>&,
                                                   const gmap::nn::AdamW<float>&,
                                                   const gmap::io::Metadata&);
template void gmap::nn::save_training_state<double>(const std::filesystem::path&,
                                                    const std::vector<gmap::nn::Parameter<double>>&,
                                                    const gmap::nn::AdamW<double>&,
                                                    const gmap::io::Metadata&);
template void gmap::nn::load_training_state<float>(const std::filesystem::path&,
                                                   std::vector<gmap::nn::Parameter<float>>&,
                                                   gmap::nn::AdamW<float>&, gmap::io::Metadata*);
template void gmap::nn::load_training_state<double>(const std::filesystem::path&,
                                                    std::vector<gmap::nn::Parameter<double>>&,
                                                    gmap::nn::AdamW<double>&, gmap::io::Metadata*);

namespace {

namespace fs = std::filesystem;
using gmap::io::Metadata;

template <class Scalar>
struct Model {
  gmap::RowMatrix<Scalar> w, dw, b, db, buffer, none;
  Model() : w(3, 4), dw(3, 4), b(1, 3), db(1, 3), buffer(1, 2) {
    for (Eigen::Index k = 0; k < w.size(); ++k) w.data()[k] = Scalar(std::sin(1.0 + double(k)));
    for (Eigen::Index k = 0; k < b.size(); ++k) b.data()[k] = Scalar(std::cos(2.0 + double(k)));
    buffer << Scalar(0.5), Scalar(-1.5);
    dw.setZero();
    db.setZero();
  }
  std::vector<gmap::nn::Parameter<Scalar>> parameters() {
    return {{"fc.weight", {w.data(), 3, 4}, {dw.data(), 3, 4}, {3, 4}, true},
            {"fc.bias", {b.data(), 1, 3}, {db.data(), 1, 3}, {3}, true},
            {"bn.running_mean", {buffer.data(), 1, 2}, {none.data(), 0, 0}, {2}, false}};
  }
  // A deterministic loss gradient: d/dθ of Σ sin(θ)·c.
  void gradients(int t) {
    for (Eigen::Index k = 0; k < w.size(); ++k)
      dw.data()[k] = Scalar(std::cos(double(w.data()[k])) * (1 + 0.1 * t));
    for (Eigen::Index k = 0; k < b.size(); ++k) db.data()[k] = Scalar(0.3 * double(b.data()[k]));
  }
};

fs::path temp_file(const std::string& stem) {
  return fs::temp_directory_path() / (stem + "_" + std::to_string(::getpid()) + ".safetensors");
}

template <class T>
class TrainingStateTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TrainingStateTest, Scalars);

TYPED_TEST(TrainingStateTest, ResumedRunEqualsUninterruptedRun) {
  using Scalar = TypeParam;
  for (bool amsgrad : {false, true}) {
    gmap::nn::AdamWOptions o;
    o.lr = 0.01;
    o.weight_decay = 0.1;
    o.amsgrad = amsgrad;
    Model<Scalar> a;
    auto pa = a.parameters();
    gmap::nn::AdamW<Scalar> opt_a(pa, o);
    for (int t = 0; t < 7; ++t) a.gradients(t), opt_a.step();
    opt_a.set_lr(0.02);  // a schedule moved it
    const fs::path path = temp_file("gmap_training_state");
    gmap::nn::save_training_state(path, pa, opt_a, {{"epoch", "3"}});
    for (int t = 7; t < 15; ++t) a.gradients(t), opt_a.step();

    Model<Scalar> b;  // fresh model, fresh optimizer with different options
    b.buffer.setZero();
    auto pb = b.parameters();
    gmap::nn::AdamW<Scalar> opt_b(pb, {});
    Metadata extra;
    gmap::nn::load_training_state(path, pb, opt_b, &extra);
    fs::remove(path);
    EXPECT_EQ(extra, (Metadata{{"epoch", "3"}}));
    EXPECT_EQ(opt_b.steps(), 7);
    EXPECT_EQ(opt_b.lr(), 0.02);
    EXPECT_EQ(opt_b.options().weight_decay, 0.1);
    EXPECT_EQ(opt_b.options().amsgrad, amsgrad);
    EXPECT_EQ(b.buffer(0, 1), Scalar(-1.5));
    for (int t = 7; t < 15; ++t) b.gradients(t), opt_b.step();
    EXPECT_EQ(a.w, b.w) << "amsgrad=" << amsgrad;  // bit for bit
    EXPECT_EQ(a.b, b.b);
    EXPECT_EQ(opt_a.state()[0].exp_avg_sq, opt_b.state()[0].exp_avg_sq);
  }
}

TYPED_TEST(TrainingStateTest, BadFilesAreRejectedAndLeaveTheStateAlone) {
  using Scalar = TypeParam;
  Model<Scalar> a;
  auto pa = a.parameters();
  gmap::nn::AdamW<Scalar> opt(pa, {});
  a.gradients(0);
  opt.step();
  const fs::path path = temp_file("gmap_training_state_bad");
  fs::remove(path);
  gmap::test::expect_error(
      [&] {
        gmap::nn::save_training_state(path, pa, opt, {{"gmap.step", "1"}});
      },
      "save_training_state", "metadata key 'gmap.step' is reserved (prefix \"gmap.\"); rename it");
  // Two optimizer parameters of one name would write their moments under one tensor name.
  auto dup = pa;
  dup[1].name = dup[0].name;
  gmap::nn::AdamW<Scalar> opt_dup(dup, {});
  gmap::test::expect_error([&] { gmap::nn::save_training_state(path, pa, opt_dup); },
                           "save_training_state",
                           "two optimizer parameters map to 'optimizer.exp_avg.fc.weight'; "
                           "parameter names must be unique");
  EXPECT_FALSE(fs::exists(path));  // refused before anything is written
  gmap::nn::save_training_state(path, pa, opt);

  auto expect_error = [&](const gmap::io::TensorMap& map, const Metadata& meta,
                          const std::string& want) {
    gmap::io::write_safetensors(path, map, meta);
    Model<Scalar> b;
    auto pb = b.parameters();
    gmap::nn::AdamW<Scalar> opt_b(pb, {});
    const auto w_before = b.w;
    try {
      gmap::nn::load_training_state(path, pb, opt_b);
      ADD_FAILURE() << "accepted; expected " << want;
    } catch (const gmap::runtime_error& e) {
      const std::string w = e.what();
      EXPECT_EQ(w.rfind("[gmap] load_training_state: " + path.string() + ": ", 0), 0u) << w;
      EXPECT_NE(w.find(want), std::string::npos) << want << " not in: " << w;
    }
    EXPECT_EQ(b.w, w_before);
    EXPECT_EQ(opt_b.steps(), 0);
    EXPECT_EQ(opt_b.state()[0].exp_avg.norm(), Scalar(0));
  };
  Metadata meta;
  const gmap::io::TensorMap good = gmap::io::read_safetensors(path, &meta);
  {
    auto m = good;
    m.erase("optimizer.exp_avg_sq.fc.bias");
    expect_error(m, meta, "missing (1): optimizer.exp_avg_sq.fc.bias");
  }
  {
    auto m = good;
    m["optimizer.exp_avg.fc.weight"].shape = {4, 3};
    expect_error(m, meta, "mis-shaped (1): optimizer.exp_avg.fc.weight");
  }
  {
    auto m = good;
    m["optimizer.momentum.fc.weight"] = m["optimizer.exp_avg.fc.weight"];
    m["stray"] = m["optimizer.exp_avg.fc.bias"];
    expect_error(m, meta, "unexpected (2): optimizer.momentum.fc.weight stray");
  }
  {
    auto m = good;
    m.erase("model.bn.running_mean");
    expect_error(m, meta, "missing (1): model.bn.running_mean");
  }
  {
    auto mm = meta;
    mm.erase("gmap.format");
    expect_error(good, mm, "metadata 'gmap.format' is missing");
    mm = meta;
    mm["gmap.format"] = "other";
    expect_error(good, mm, "format 'other'");
    mm = meta;
    mm["gmap.step"] = "-3";
    expect_error(good, mm, "gmap.step");
    mm = meta;
    mm["gmap.adamw.beta1"] = "1.5";
    expect_error(good, mm, "stored hyper-parameters are invalid");
    mm = meta;
    mm["gmap.adamw.eps"] = "abc";
    expect_error(good, mm, "is not a number");
    mm = meta;
    mm["gmap.adamw.amsgrad"] = "yes";
    expect_error(good, mm, "amsgrad");
  }
  fs::remove(path);
  Model<Scalar> b;
  auto pb = b.parameters();
  gmap::test::expect_error<gmap::runtime_error>(  // no file: the reader names it
      [&] { gmap::nn::load_training_state(path, pb, opt); }, "read_safetensors",
      "cannot open '" + path.string() + "'; check the path");
}

}  // namespace
