// gmap::model::MaskedPointModel (Point-MAE pre-training of the MSFE's first scale): the seeded
// mask, central-difference gradients of every trainable tensor (mask token included), names that
// load into a Gmap by name (and mis-shaped ones that are reported), an overfit check, and every
// bad input's error.
#include "gmap/model/pretrain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "error_check.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/geometry/normalize.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/state_dict.hpp"
#include "model_check.hpp"

namespace model = gmap::model;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_model::Md;
using gmap::test_model::micro_config;
using gmap::test_model::random_cloud;

template class gmap::model::MaskedPointModel<float, Cpu>;
template class gmap::model::MaskedPointModel<double, Reference>;
template class gmap::model::MaskedPointModel<double, Cpu>;

TEST(RandomPatchMask, HidesRoundRatioTimesMAndIsAFunctionOfTheSeed) {
  for (Eigen::Index m : {2, 16, 128}) {
    for (double r : {0.3, 0.6, 0.9}) {
      const auto n = Eigen::Index(std::llround(r * double(m)));
      if (n < 1 || n > m - 1) continue;
      const model::PatchMask a = model::random_patch_mask(m, r, 5);
      EXPECT_EQ(Eigen::Index(a.masked.size()), n) << m << " " << r;
      EXPECT_EQ(Eigen::Index(a.visible.size()), m - n);
      std::set<Eigen::Index> all(a.masked.begin(), a.masked.end());
      all.insert(a.visible.begin(), a.visible.end());
      EXPECT_EQ(Eigen::Index(all.size()), m);  // a partition
      EXPECT_EQ(*all.begin(), 0);
      EXPECT_EQ(*all.rbegin(), m - 1);
      EXPECT_TRUE(std::is_sorted(a.masked.begin(), a.masked.end()));
      EXPECT_TRUE(std::is_sorted(a.visible.begin(), a.visible.end()));
      const model::PatchMask b = model::random_patch_mask(m, r, 5);
      EXPECT_EQ(a.masked, b.masked);
    }
  }
  // Other seeds give other subsets (of C(128, 77) subsets, a repeat in 8 draws has ~0 chance).
  std::set<std::vector<Eigen::Index>> seen;
  for (std::uint64_t s = 0; s < 8; ++s) seen.insert(model::random_patch_mask(128, 0.6, s).masked);
  EXPECT_EQ(seen.size(), 8u);
}

TEST(RandomPatchMask, RejectsRatiosThatHideNothingOrEverything) {
  for (double r : {0.0, 1.0, -0.5, 1.5, 0.01, 0.99, std::nan("")})
    gmap::test::expect_error([&] { model::random_patch_mask(16, r, 0); }, "random_patch_mask",
                             "ratio");
}

TEST(MaskedPointModel, ParameterNamesAreMsfesAndPretrains) {
  model::MaskedPointModel<float> net(model::Config::tiny());
  std::set<std::string> names;
  for (const auto& p : net.parameters()) names.insert(p.name);
  for (const char* n :
       {"msfe.patch_embeds.0.first_conv.0.weight", "msfe.patch_embeds.0.second_conv.1.running_var",
        "msfe.pos_embeds.0.fc2.bias", "msfe.encoders.0.blocks.3.attn.qkv.weight",
        "msfe.encoders.0.norm.weight", "pretrain.mask_token", "pretrain.decoder_pos.fc1.weight",
        "pretrain.decoder.blocks.1.mlp.fc2.weight", "pretrain.decoder.norm.bias",
        "pretrain.head.weight", "pretrain.head.bias"})
    EXPECT_TRUE(names.count(n)) << n;
  EXPECT_FALSE(names.count("pretrain.decoder.blocks.2.norm1.weight"));  // depth 2 by default
  for (const auto& n : names)
    EXPECT_TRUE(n.rfind("msfe.", 0) == 0 || n.rfind("pretrain.", 0) == 0) << n;
  for (const auto& p : net.parameters()) {
    if (p.name == "pretrain.head.weight") {
      EXPECT_EQ(p.shape, (std::vector<std::int64_t>{96, 128}));
    }
    if (p.name == "pretrain.mask_token") {
      EXPECT_EQ(p.shape, (std::vector<std::int64_t>{1, 1, 128}));
    }
  }
  model::MaskedPointModel<float> deep(model::Config::tiny(), 4);
  EXPECT_EQ(deep.decoder_depth(), 4);
}

// Central differences in double for every trainable tensor, the mask token included.
TEST(MaskedPointModel, GradientsMatchCentralDifferences) {
  for (bool cloud_norm : {true, false}) {
    model::Config c = micro_config();
    c.cloud_norm = cloud_norm;
    model::MaskedPointModel<double, Reference> net(c, 2, 3);
    net.train(true);
    const Md X = gmap::normalize(random_cloud(64, 11)).points;
    model::MaskedPointModel<double, Reference>::Cache cache;
    auto loss = [&] { return net.forward(X, 0.6, 4, cache); };
    auto grads = [&] {
      net.zero_grad();
      loss();
      net.backward(cache, 0.7);  // dloss scales every gradient
    };
    // expect_parameter_gradients compares with the FD of loss(): scale it the same way.
    gmap::test_model::expect_parameter_gradients(
        net.parameters(), [&] { return 0.7 * loss(); }, grads, 6, 9);
    EXPECT_GT(net.mask_token_grad().norm(), 0.0);
    EXPECT_EQ(Eigen::Index(cache.mask.masked.size()), 10);  // round(0.6 · 16)
  }
}

// The same weights in float on backend::Cpu and in double on the Reference backend.
TEST(MaskedPointModel, FloatCpuMatchesDoubleReference) {
  const model::Config c = micro_config();
  model::MaskedPointModel<double, Reference> d(c, 2, 5);
  model::MaskedPointModel<float, Cpu> f(c, 2, 0);
  auto pd = d.parameters();
  auto pf = f.parameters();
  gmap::nn::load_state_dict(pf, gmap::nn::state_dict(pd));
  d.train(true);
  f.train(true);
  const Md X = gmap::normalize(random_cloud(64, 12)).points;
  model::MaskedPointModel<double, Reference>::Cache cd;
  model::MaskedPointModel<float, Cpu>::Cache cf;
  const double ld = d.forward(X, 0.6, 1, cd);
  const double lf = f.forward(X.cast<float>(), 0.6, 1, cf);
  EXPECT_NEAR(lf, ld, 1e-4 * ld);
}

// A pre-trained state_dict's msfe.* tensors load into a Gmap by name: every scale-0 tensor of
// the patch embedding, position MLP and first encoder, none mis-shaped, nothing else touched.
TEST(MaskedPointModel, WeightsLoadIntoGmapByName) {
  for (bool merge : {true, false}) {
    model::Config c = model::Config::tiny();
    c.token_merge = merge;
    model::MaskedPointModel<float> pre(c, 2, 7);
    const gmap::io::TensorMap sd = gmap::nn::state_dict(pre.parameters());
    model::Gmap<float> net(c, 1);
    auto ps = net.parameters();
    const auto report = gmap::nn::load_state_dict(ps, sd, gmap::nn::LoadMode::Lenient);
    EXPECT_TRUE(report.mismatched.empty()) << report.to_string();
    std::set<std::string> scale0;
    for (const auto& p : net.parameters())
      for (const char* s : {"msfe.patch_embeds.0.", "msfe.pos_embeds.0.", "msfe.encoders.0."})
        if (p.name.rfind(s, 0) == 0) scale0.insert(p.name);
    EXPECT_EQ(std::set<std::string>(report.loaded.begin(), report.loaded.end()), scale0);
    std::size_t msfe_in_file = 0;
    for (const auto& [name, t] : sd)
      if (name.rfind("msfe.", 0) == 0) ++msfe_in_file;
    EXPECT_EQ(msfe_in_file, scale0.size());
    for (const auto& u : report.unexpected) EXPECT_EQ(u.rfind("pretrain.", 0), 0u) << u;
    // The values arrived.
    const auto after = gmap::nn::state_dict(net.parameters());
    for (const auto& n : scale0) EXPECT_EQ(after.at(n).values, sd.at(n).values) << n;
  }
  // Another width: every scale-0 weight is reported mis-shaped (nothing assigned to them).
  model::Config other = model::Config::tiny();
  for (auto& s : other.scales) s.dim = 64;
  model::MaskedPointModel<float> pre(model::Config::tiny());
  model::Gmap<float> net(other, 1);
  auto ps = net.parameters();
  const auto report = gmap::nn::load_state_dict(ps, gmap::nn::state_dict(pre.parameters()),
                                                gmap::nn::LoadMode::Lenient);
  EXPECT_FALSE(report.mismatched.empty());
}

// Learning works: on 2 shapes with their masks fixed, AdamW drives the Chamfer loss down by a
// large factor within a bounded number of steps (memorisation; a broken backward stalls).
TEST(MaskedPointModel, OverfitsTwoShapes) {
  model::Config c;
  c.points = 256;
  c.scales = {{32, 16, 32}};
  c.depth = 2;
  c.heads = 2;
  c.mlp_ratio = 2.0;
  c.pointnet_a = 16;
  c.pointnet_b = 32;
  c.pointnet_c = 32;
  c.pos_hidden = 16;
  model::MaskedPointModel<float> net(c, 2, 0);
  net.train(true);
  // A sphere and a box surface, normalized.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(-1, 1);
  gmap::RowMatrix<float> sphere(256, 3), box(256, 3);
  for (Eigen::Index i = 0; i < 256; ++i) {
    Eigen::Vector3d p(g(rng), g(rng), g(rng));
    sphere.row(i) = p.normalized().cast<float>().transpose();
    Eigen::Vector3d q(u(rng), 0.5 * u(rng), 0.3 * u(rng));
    const int face = int(i % 3);
    q[face] = (i % 2 ? 1.0 : -1.0) * (face == 0 ? 1.0 : face == 1 ? 0.5 : 0.3);
    box.row(i) = q.cast<float>().transpose();
  }
  const gmap::RowMatrix<float> shapes[2] = {gmap::normalize(sphere).points,
                                            gmap::normalize(box).points};
  auto params = net.parameters();
  gmap::nn::AdamWOptions ao;
  ao.lr = 3e-3;
  ao.weight_decay = 0.0;
  gmap::nn::AdamW<float> adamw(params, ao);
  model::MaskedPointModel<float>::Cache cache;
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    net.zero_grad();
    double l = 0;
    for (int s = 0; s < 2; ++s) {
      l += net.forward(shapes[s], 0.6, std::uint64_t(s), cache) / 2;
      net.backward(cache, 0.5f);
    }
    if (step == 0) first = l;
    last = l;
    adamw.step();
    if (step > 50 && last < first / 10) break;
  }
  EXPECT_LT(last, first / 10) << "first " << first << " last " << last;
}

TEST(MaskedPointModel, RejectsBadInput) {
  const model::Config c = micro_config();
  model::MaskedPointModel<double, Reference> net(c);
  net.train(true);
  model::MaskedPointModel<double, Reference>::Cache cache;
  const Md X = random_cloud(64, 1);
  gmap::test::expect_error([&] { net.backward(cache); }, "MaskedPointModel::backward", "forward");
  gmap::test::expect_error([&] { net.forward(random_cloud(10, 1), 0.6, 0, cache); },
                           "MaskedPointModel::forward", "N ≥");
  gmap::test::expect_error([&] { net.forward(Md::Zero(64, 2), 0.6, 0, cache); },
                           "MaskedPointModel::forward", "N × 3");
  gmap::test::expect_error([&] { net.forward(X, 1.0, 0, cache); }, "random_patch_mask", "ratio");
  Md bad = X;
  bad(3, 1) = std::nan("");
  EXPECT_THROW(net.forward(bad, 0.6, 0, cache), gmap::invalid_argument);
  EXPECT_THROW(net.backward(cache), gmap::invalid_argument);  // the failed forward left no state
  gmap::test::expect_error([&] { model::MaskedPointModel<float> m(c, 0); }, "MaskedPointModel",
                           "decoder depth");
  model::Config heads = c;
  heads.heads = 3;
  gmap::test::expect_error([&] { model::MaskedPointModel<float> m(heads); }, "MaskedPointModel",
                           "heads");
  // A valid forward then backward works after the errors.
  EXPECT_GT(net.forward(X, 0.6, 0, cache), 0.0);
  net.backward(cache);
}
