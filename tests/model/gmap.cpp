// gmap::model: Config round trips, the finite-difference gradients of the whole trunk with each
// head (Seg-Net, Para-Net, Afford-Net), weights files with their config, perceive()'s contract,
// and every bad input's error.
#include "gmap/model/gmap.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/model/objectives.hpp"
#include "model_check.hpp"

namespace model = gmap::model;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_model::Md;
using gmap::test_model::micro_config;
using gmap::test_model::random_cloud;

template class gmap::model::Gmap<float, Cpu>;
template class gmap::model::Gmap<double, Reference>;
template class gmap::model::Msfe<double, Cpu>;
template class gmap::model::Pfe<double, Cpu>;

TEST(Config, RoundTripsThroughItsString) {
  for (const model::Config& c : {model::Config::base(), model::Config::tiny(), micro_config()}) {
    const model::Config back = model::Config::parse(c.to_string());
    EXPECT_EQ(back, c) << c.to_string();
  }
  model::Config independent = model::Config::tiny();
  independent.token_merge = false;
  EXPECT_EQ(model::Config::parse(independent.to_string()), independent);
  EXPECT_EQ(model::Config::base().feature_dim(), 256);
  EXPECT_EQ(model::Config::base().propagated_dim(), 3 * 384);
}

TEST(Config, RejectsBadSizes) {
  using gmap::test::expect_error;
  model::Config c = model::Config::tiny();
  c.heads = 5;  // does not divide 128
  expect_error([&] { c.validate(); }, "Config::validate",
               "scale 0 width 128 is not a multiple of heads = 5");
  c = model::Config::tiny();
  c.scales[1].centers = 1000;  // more than the previous scale
  expect_error([&] { model::Gmap<float> g(c); }, "Msfe",
               "scale 1 (1000 centres, 8 neighbours, width 128) needs 1 ≤ m, k ≤ the previous "
               "scale's 128 points");
  c = model::Config::tiny();
  c.scales.clear();
  expect_error([&] { model::Gmap<float> g(c); }, "Msfe", "no scales; use Config::tiny()");
  expect_error([&] { model::Pfe<double, Cpu> p(c); }, "Pfe", "no scales");
  expect_error([] { model::Config::parse("scales="); }, "Config::parse", "no scales");
  // Every other size, one at a time (heads = 0 is refused here, before any division by it).
  for (const char* bad : {"depth=0", "heads=0", "mlp_ratio=0", "pointnet=8x0x8", "pos_hidden=0",
                          "pfe=", "head_hidden=0", "part_classes=1", "noise_dim=-1", "proposals=0",
                          "cluster_radius=nan", "min_instance_points=0", "max_revolute_range=0",
                          "max_prismatic_range=-1"})
    expect_error([&] { model::Config::parse(bad); }, "Config::parse",
                 "a size is out of range in points=8192;scales=");
  expect_error([] { model::Config::parse("pfe=8,0"); }, "Config::parse", "pfe_dims must be ≥ 1");
}

TEST(Config, ParseRejectsMalformedText) {
  using gmap::test::expect_error;
  const std::string fn = "Config::parse";
  expect_error([] { model::Config::parse("depth=x"); }, fn, "'x' is not a list of integers");
  expect_error([] { model::Config::parse("depth=2;colour=3"); }, fn,
               "unknown key 'colour' in 'depth=2;colour=3'");
  expect_error([] { model::Config::parse("depth=1,2"); }, fn, "'1,2' is not one integer");
  expect_error([] { model::Config::parse("points="); }, fn, "'' is not one integer");
  expect_error([] { model::Config::parse("mlp_ratio=2x"); }, fn, "'2x' is not a number");
  expect_error([] { model::Config::parse("cluster_radius="); }, fn, "'' is not a number");
  expect_error([] { model::Config::parse("depth=2;heads"); }, fn, "'heads' is not key=value");
  expect_error([] { model::Config::parse("scales=16x8x16,8x4"); }, fn,
               "scale '8x4' is not centres x neighbours x dim");
  expect_error([] { model::Config::parse("scales=16x8x16x1"); }, fn,
               "scale '16x8x16x1' is not centres x neighbours x dim");
  expect_error([] { model::Config::parse("pointnet=8x8"); }, fn, "pointnet needs a x b x c");
  EXPECT_EQ(model::Config::parse("depth=2;;").depth, 2);  // empty items are skipped
}

TEST(Gmap, ParameterNamesFollowTheModuleTree) {
  model::Gmap<float> net(model::Config::base(), 0);
  std::set<std::string> names;
  for (const auto& p : net.parameters()) names.insert(p.name);
  for (const char* n :
       {"msfe.encoders.0.blocks.3.attn.qkv.weight", "msfe.encoders.2.norm.bias",
        "msfe.patch_embeds.0.first_conv.0.weight", "msfe.merges.1.weight",
        "msfe.pos_embeds.2.fc2.bias", "pfe.convs.0.0.weight", "pfe.convs.1.1.running_var",
        "seg.movable.fc1.weight", "seg.part.fc2.bias", "seg.offset.fc2.weight",
        "para.orientation.fc1.weight", "para.range.fc2.bias", "afford.proposal.fc1.weight",
        "afford.score.fc2.weight"})
    EXPECT_TRUE(names.count(n)) << n;
  const auto sd = net.state_dict();
  EXPECT_EQ(sd.at("pfe.convs.0.0.weight").shape, (std::vector<std::int64_t>{512, 2 * 3 * 384}));
  EXPECT_EQ(sd.at("msfe.merges.1.weight").shape, (std::vector<std::int64_t>{384, 384}));
}

// The trunk and each head against central differences in double (input positions excluded).
class GmapGradients : public ::testing::TestWithParam<bool> {};

TEST_P(GmapGradients, SegNetThroughTheTrunk) {
  model::Config c = micro_config();
  c.token_merge = GetParam();
  model::Gmap<double, Reference> net(c, 3);
  net.train(true);
  const Md X = random_cloud(64, 1), Y = random_cloud(40, 2);
  const Md r1 = random_cloud(40, 3).leftCols(1), r2 = random_cloud(40, 4), r3 = random_cloud(40, 5);
  model::Gmap<double, Reference>::Cache cache;
  auto loss = [&] {
    const Md& F = net.features(X, Y, cache);
    const auto s = net.seg().forward(F, cache.seg);
    return s.movable->cwiseProduct(r1).sum() + s.part->cwiseProduct(r2).sum() +
           s.offset->cwiseProduct(r3).sum();
  };
  auto grads = [&] {
    net.zero_grad();
    loss();
    const Md& dF = net.seg().backward(r1, r2, r3, cache.seg);
    net.features_backward(dF, cache);
  };
  gmap::test_model::expect_parameter_gradients(net.parameters(), loss, grads);
}

TEST_P(GmapGradients, ParaNetThroughTheTrunk) {
  model::Config c = micro_config();
  c.token_merge = GetParam();
  model::Gmap<double, Reference> net(c, 4);
  net.train(true);
  const Md X = random_cloud(64, 6), Y = random_cloud(30, 7);
  std::vector<int> labels(30);
  for (int i = 0; i < 30; ++i) labels[std::size_t(i)] = i % 3;  // two parts and static
  const std::vector<int> kappas{1, 2};
  const Md r = random_cloud(2, 8), r1 = random_cloud(2, 9).leftCols(1);
  model::Gmap<double, Reference>::Cache cache;
  auto loss = [&] {
    const Md& F = net.features(X, Y, cache);
    const auto o = net.para().forward(F, labels, kappas, cache.para);
    return o.type_logit->cwiseProduct(r1).sum() + o.direction->cwiseProduct(r).sum() +
           2 * o.position->cwiseProduct(r).sum() + o.state->cwiseProduct(r1).sum() -
           o.range->cwiseProduct(r1).sum();
  };
  auto grads = [&] {
    net.zero_grad();
    loss();
    model::ParaGrads<double> g{r1, r, 2 * r, r1, -r1};
    const Md& dF = net.para().backward(g, cache.para);
    net.features_backward(dF, cache);
  };
  gmap::test_model::expect_parameter_gradients(net.parameters(), loss, grads);
}

TEST_P(GmapGradients, AffordNetThroughTheTrunk) {
  model::Config c = micro_config();
  c.token_merge = GetParam();
  model::Gmap<double, Reference> net(c, 5);
  net.train(true);
  const Md X = random_cloud(64, 10), Y = random_cloud(20, 11);
  const std::vector<Eigen::Index> points{3, 17};
  const std::vector<int> action{1, 0};
  std::mt19937_64 rng(1);
  const Md z = net.afford().sample_noise(2 * 4, rng);
  const Md rR = random_cloud(8, 12) * Md::Ones(3, 3).leftCols(3);
  Md rR9(8, 9);
  rR9 << rR, rR.rowwise().reverse(), rR * 0.5;
  const Md rs = random_cloud(2, 13).leftCols(1);
  Md Rin = random_cloud(2, 14) * 0.3;
  Md R9(2, 9);
  R9 << Rin, Rin, Rin;
  model::Gmap<double, Reference>::Cache cache;
  model::AffordNet<double, Reference>::ProposalCache pc;
  model::AffordNet<double, Reference>::ScoreCache sc;
  Md Fp(2, c.feature_dim());
  auto loss = [&] {
    const Md& F = net.features(X, Y, cache);
    for (int i = 0; i < 2; ++i) Fp.row(i) = F.row(points[std::size_t(i)]);
    const Md& R = net.afford().propose(Fp, z, action, pc);
    const Md& s = net.afford().score(Fp, R9, action, sc);
    return R.cwiseProduct(rR9).sum() + s.cwiseProduct(rs).sum();
  };
  auto grads = [&] {
    net.zero_grad();
    const double l = loss();
    (void)l;
    Md dFp = net.afford().propose_backward(rR9, pc);
    dFp += net.afford().score_backward(rs, sc);
    Md dF = Md::Zero(20, c.feature_dim());
    for (int i = 0; i < 2; ++i) dF.row(points[std::size_t(i)]) += dFp.row(i);
    net.features_backward(dF, cache);
  };
  gmap::test_model::expect_parameter_gradients(net.parameters(), loss, grads);
}

INSTANTIATE_TEST_SUITE_P(MergeAndIndependent, GmapGradients, ::testing::Values(true, false));

TEST(Gmap, FloatCpuMatchesDoubleReference) {
  const model::Config c = micro_config();
  model::Gmap<double, Reference> ref(c, 9);
  model::Gmap<float, Cpu> fast(c, 0);
  fast.load(ref.state_dict(gmap::io::DType::F64));
  const Md X = random_cloud(64, 15), Y = random_cloud(50, 16);
  model::Gmap<double, Reference>::Cache cr;
  model::Gmap<float, Cpu>::Cache cf;
  const Md Fr = ref.features(X, Y, cr);
  const Md Ff = fast.features(X.cast<float>(), Y.cast<float>(), cf).cast<double>();
  EXPECT_LT((Fr - Ff).cwiseAbs().maxCoeff(), 1e-4 * std::max(1.0, Fr.cwiseAbs().maxCoeff()));
}

TEST(Gmap, WeightsFileCarriesItsConfig) {
  const auto dir = std::filesystem::temp_directory_path() / "gmap_model_test";
  std::filesystem::create_directories(dir);
  const auto path = dir / "micro.safetensors";
  model::Gmap<float> a(micro_config(), 11);
  a.save(path);
  gmap::io::Metadata meta;
  gmap::io::read_safetensors(path, &meta);
  EXPECT_EQ(meta.at("gmap.format"), model::weights_format);
  EXPECT_EQ(model::Config::parse(meta.at("gmap.config")), micro_config());
  auto b = model::Gmap<float>::from_file(path);
  const auto pa = a.parameters();
  const auto pb = b.parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i)
    EXPECT_EQ(Md(pa[i].value.cast<double>()), Md(pb[i].value.cast<double>())) << pa[i].name;
  // Another config: the metadata check names both configs.
  model::Config other = micro_config();
  other.pfe_dims = {16, 12};
  model::Gmap<float> c(other, 0);
  gmap::test::expect_error<gmap::runtime_error>([&] { c.load(path); }, "Gmap::load",
                                                "was saved for config");
  // Without metadata: the first mis-shaped tensor and both shapes.
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { c.load(a.state_dict()); }, "Gmap::load",
      "tensor 'pfe.convs.1.0.weight' has shape (8, 16) but the network expects (12, 16)");
  std::filesystem::remove_all(dir);
}

TEST(Gmap, WeightsFileWithoutOrWithABadConfigIsRefused) {
  const auto dir = std::filesystem::temp_directory_path() / "gmap_model_test_bad_config";
  std::filesystem::create_directories(dir);
  model::Gmap<float> net(micro_config(), 12);
  const auto plain = dir / "plain.safetensors", bad = dir / "bad.safetensors";
  gmap::io::write_safetensors(plain, net.state_dict());
  gmap::io::write_safetensors(bad, net.state_dict(), {{"gmap.config", "depth=x"}});
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { model::Gmap<float>::from_file(plain); }, "Gmap::from_file",
      "has no gmap.config metadata; construct Gmap with its Config and call load(path)");
  net.load(plain);  // without metadata, load(path) checks the tensors only
  // The parse error is reported inside the runtime_error, since it is the file's content.
  const std::string why =
      "bad gmap.config metadata ([gmap] Config::parse: 'x' is not a list of integers)";
  gmap::test::expect_error<gmap::runtime_error>([&] { net.load(bad); }, "Gmap::load", why);
  gmap::test::expect_error<gmap::runtime_error>([&] { model::Gmap<float>::from_file(bad); },
                                                "Gmap::from_file", why);
  std::filesystem::remove_all(dir);
}

TEST(Gmap, PerceiveLabelsEveryPointAndChecksItsInput) {
  model::Gmap<float> net(micro_config(), 1);
  for (Eigen::Index n : {Eigen::Index(16), Eigen::Index(64), Eigen::Index(500)}) {
    const gmap::PointCloud<float> cloud = random_cloud<float>(n, 20 + n) * 0.4f;
    const gmap::Perception<float> p = net.perceive(cloud);
    ASSERT_EQ(Eigen::Index(p.part_label.size()), n);
    for (int l : p.part_label) {
      EXPECT_GE(l, 0);
      EXPECT_LE(l, int(p.parts.size()));
    }
    for (const auto& part : p.parts) {
      EXPECT_NEAR(part.joint.axis.norm(), 1.0f, 1e-5f);
      EXPECT_GE(part.joint.state, 0.0f);
      EXPECT_LE(part.joint.state, 1.0f);
      EXPECT_GT(part.joint.range, 0.0f);
    }
  }
  gmap::PointCloud<float> few = random_cloud<float>(15, 3);
  gmap::test::expect_error<gmap::invalid_argument>([&] { net.perceive(few); }, "Gmap::segment",
                                                   "needs at least 16");
  gmap::PointCloud<float> bad = random_cloud<float>(100, 3);
  bad(7, 1) = std::numeric_limits<float>::quiet_NaN();
  gmap::test::expect_error<gmap::invalid_argument>([&] { net.perceive(bad); }, "Gmap::segment",
                                                   "NaN");
}

TEST(Msfe, BackwardChecksItsGradientsAndCallOrder) {
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  model::Gmap<float> net(micro_config(), 13);  // scales 16x8x16, 8x4x16, 4x4x16
  net.train(true);
  model::Msfe<float>::Cache cache;
  std::vector<Mf> dtokens(3);
  expect_error([&] { net.msfe().backward(dtokens, cache); }, "Msfe::backward",
               "need 3 token gradients and a cache from forward");
  net.msfe().forward(random_cloud<float>(64, 14), cache);
  std::vector<Mf> two(2);
  expect_error([&] { net.msfe().backward(two, cache); }, "Msfe::backward",
               "need 3 token gradients");
  dtokens[1] = Mf::Zero(5, 16);
  expect_error([&] { net.msfe().backward(dtokens, cache); }, "Msfe::backward",
               "dtokens[1] is 5x16, expected 8x16");
  dtokens.assign(3, Mf());
  dtokens[2] = Mf::Ones(4, 16);
  net.msfe().backward(dtokens, cache);  // empty entries mean zero
  EXPECT_EQ(dtokens[0].rows(), 16);
}

TEST(Pfe, ForwardAndBackwardCheckTheirInputs) {
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  model::Gmap<float> net(micro_config(), 15);  // D = 8
  net.train(true);
  model::Gmap<float>::Cache cache;
  const Mf X = random_cloud<float>(64, 16), Y = random_cloud<float>(20, 17);
  net.features(X, Y, cache);  // cache.centers and cache.tokens of every scale
  auto& pfe = net.pfe();
  model::Pfe<float>::Cache pc;
  std::vector<Mf> dtokens;
  expect_error([&] { pfe.backward(Mf::Zero(20, 8), pc, dtokens); }, "Pfe::backward",
               "dF is 20x8; call forward with this cache first and pass N' × D");
  const std::vector<const Mf*> two(cache.centers.begin(), cache.centers.begin() + 2);
  expect_error([&] { pfe.forward(Y, two, cache.tokens, pc); }, "Pfe::forward",
               "expected 3 scales of centres and tokens");
  expect_error([&] { pfe.forward(Y, cache.centers, two, pc); }, "Pfe::forward",
               "expected 3 scales");
  std::vector<const Mf*> tokens = cache.tokens;
  const Mf narrow = Mf::Zero(8, 12), short_rows = Mf::Zero(7, 16);
  tokens[1] = &narrow;
  expect_error([&] { pfe.forward(Y, cache.centers, tokens, pc); }, "Pfe::forward",
               "scale 1 has 8x12 tokens for 8 centres; expected width 16");
  tokens[1] = &short_rows;
  expect_error([&] { pfe.forward(Y, cache.centers, tokens, pc); }, "Pfe::forward",
               "scale 1 has 7x16 tokens for 8 centres");
  expect_error([&] { pfe.backward(Mf::Zero(20, 8), pc, dtokens); }, "Pfe::backward",
               "call forward with this cache first");  // the failed forward left no output
  pfe.forward(Y, cache.centers, cache.tokens, pc);
  expect_error([&] { pfe.backward(Mf::Zero(19, 8), pc, dtokens); }, "Pfe::backward", "dF is 19x8");
  expect_error([&] { pfe.backward(Mf::Zero(20, 7), pc, dtokens); }, "Pfe::backward", "dF is 20x7");
  pfe.backward(Mf::Ones(20, 8), pc, dtokens);
  ASSERT_EQ(dtokens.size(), 3u);
  EXPECT_EQ(dtokens[1].rows(), 8);
}

TEST(SegNet, BackwardNeedsAForward) {
  model::SegNet<float> seg(micro_config());
  model::SegNet<float>::Cache c;
  const gmap::RowMatrix<float> none;
  gmap::test::expect_error([&] { seg.backward(none, none, none, c); }, "SegNet::backward",
                           "call forward with this cache first");
  seg.forward(gmap::RowMatrix<float>::Ones(5, 8), c);
  EXPECT_EQ(seg.backward(none, none, none, c).rows(), 5);
}

TEST(ParaNet, RejectsBadPartsAndCallOrder) {
  using gmap::test::expect_error;
  const std::string fn = "ParaNet::forward";
  model::ParaNet<float> para(micro_config());
  model::ParaNet<float>::Cache c;
  const gmap::RowMatrix<float> F = random_cloud<float>(6, 18).replicate(1, 3).leftCols(8);
  const std::vector<int> labels{0, 0, 1, 1, 2, 2}, one{1}, none;
  expect_error([&] { para.backward(model::ParaGrads<float>{}, c); }, "ParaNet::backward",
               "call forward with this cache first");
  expect_error([&] { para.forward(F, labels, none, c); }, fn, "no part κ given; pass at least one");
  expect_error([&] { para.forward(F, std::span<const int>(labels).first(5), one, c); }, fn,
               "got 5 labels for 6 points; pass one label per feature row");
  const std::vector<int> missing{1, 3}, zero{0}, negative{-1};
  expect_error([&] { para.forward(F, labels, missing, c); }, fn,
               "part κ = 3 has no points; pass the label of a segmented part");
  expect_error([&] { para.forward(F, labels, zero, c); }, fn,
               "part κ = 0 is not a part label (0 is static, parts are >= 1)");
  expect_error([&] { para.forward(F, labels, negative, c); }, fn, "part κ = -1 is not a part");
  expect_error([&] { para.backward(model::ParaGrads<float>{}, c); }, "ParaNet::backward",
               "call forward with this cache first");  // no failed forward left a cache
  const std::vector<int> kappas{2, 1};
  EXPECT_EQ(para.forward(F, labels, kappas, c).direction->rows(), 2);
  EXPECT_EQ(para.backward(model::ParaGrads<float>{}, c).rows(), 6);
}

TEST(AffordNet, RejectsBadShapesActionsAndCallOrder) {
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  model::Gmap<float> gmap_net(micro_config(), 21);  // D = 8, noise_dim = 2
  auto& net = gmap_net.afford();
  model::AffordNet<float>::ProposalCache pc;
  model::AffordNet<float>::ScoreCache sc;
  const Mf Fp = Mf::Ones(2, 8), z = Mf::Zero(8, 2), R = Mf::Zero(2, 9);
  const std::vector<int> action{1, 0}, one{1}, two{1, 2};
  expect_error([&] { net.propose_backward(Mf::Zero(8, 9), pc); }, "AffordNet::propose_backward",
               "call propose first");
  expect_error([&] { net.score_backward(Mf::Zero(2, 1), sc); }, "AffordNet::score_backward",
               "call score first");
  for (const std::string fn : {"AffordNet::propose", "AffordNet::score"}) {
    const bool p = fn == "AffordNet::propose";
    auto call = [&](const Mf& f, const std::vector<int>& a) {
      if (p)
        net.propose(f, z, a, pc);
      else
        net.score(f, R, a, sc);
    };
    expect_error([&] { call(Mf::Ones(2, 7), action); }, fn,
                 "features have 7 columns, expected D = 8");
    expect_error([&] { call(Fp, one); }, fn, "got 1 actions for 2 points; pass one aᵗ per point");
    expect_error([&] { call(Fp, two); }, fn, "action 2 is not 0 (push) or 1 (pull)");
  }
  expect_error([&] { net.propose(Fp, Mf::Zero(7, 2), action, pc); }, "AffordNet::propose",
               "z is 7x2, expected (B·n) x 2 for B = 2 points");
  expect_error([&] { net.propose(Fp, Mf::Zero(8, 3), action, pc); }, "AffordNet::propose",
               "z is 8x3");
  expect_error([&] { net.propose(Mf(0, 8), Mf(0, 2), std::vector<int>{}, pc); },
               "AffordNet::propose", "z is 0x2, expected (B·n) x 2 for B = 0 points");
  expect_error([&] { net.score(Fp, Mf::Zero(2, 6), action, sc); }, "AffordNet::score",
               "R is 2x6, expected 2x9 (one row-major rotation per point)");
  expect_error([&] { net.score(Fp, Mf::Zero(3, 9), action, sc); }, "AffordNet::score", "R is 3x9");
  EXPECT_EQ(net.propose(Fp, z, action, pc).rows(), 8);
  EXPECT_EQ(net.score(Fp, R, action, sc).rows(), 2);
  EXPECT_EQ(net.propose_backward(Mf::Ones(8, 9), pc).rows(), 2);
  EXPECT_EQ(net.score_backward(Mf::Ones(2, 1), sc).rows(), 2);
}

TEST(GroupInstances, RejectsBadShapesParametersAndNonFinitePoints) {
  using gmap::test::expect_error;
  const std::string fn = "group_instances";
  const Md Y = random_cloud(5, 19), mov = Md::Ones(5, 1), part = Md::Zero(5, 3);
  const Md off = Md::Zero(5, 3);
  expect_error([&] { model::group_instances(Y.leftCols(2), mov, part, off, 0.1, 1); }, fn,
               "shapes do not agree: Y 5x2, movable 5x1, part 5x3, offset 5x3; pass N' × 3, N' × "
               "1, N' × C (C ≥ 2) and N' × 3");
  expect_error([&] { model::group_instances(Y, mov.topRows(4), part, off, 0.1, 1); }, fn,
               "movable 4x1");
  expect_error([&] { model::group_instances(Y, Md::Ones(5, 2), part, off, 0.1, 1); }, fn,
               "movable 5x2");
  expect_error([&] { model::group_instances(Y, mov, part.leftCols(1), off, 0.1, 1); }, fn,
               "part 5x1");
  expect_error([&] { model::group_instances(Y, mov, part.topRows(4), off, 0.1, 1); }, fn,
               "part 4x3");
  expect_error([&] { model::group_instances(Y, mov, part, off.leftCols(2), 0.1, 1); }, fn,
               "offset 5x2");
  for (double r : {0.0, -1.0, std::nan("")})
    expect_error([&] { model::group_instances(Y, mov, part, off, r, 1); }, fn,
                 "need radius > 0 and min_points ≥ 1");
  expect_error([&] { model::group_instances(Y, mov, part, off, 0.1, 0); }, fn,
               "need radius > 0 and min_points ≥ 1");
  Md bad = off;
  bad(3, 2) = std::numeric_limits<double>::infinity();
  expect_error([&] { model::group_instances(Y, mov, part, bad, 0.1, 1); }, fn,
               "point 3 has a non-finite shifted position");
  const Md fixed = -mov;  // static points: their offsets are never used
  EXPECT_EQ(model::group_instances(Y, fixed, part, bad, 0.1, 1).labels.size(), 5u);
}

TEST(SegTargets, RejectsBadLabelsAndShapes) {
  using gmap::test::expect_error;
  const Md Y = random_cloud(4, 20);
  const std::vector<int> labels{0, 1, 1, 2}, high{0, 1, 3, 2}, negative{0, -1, 1, 2};
  const std::vector<gmap::JointType> types{gmap::JointType::revolute, gmap::JointType::prismatic};
  expect_error([&] { model::seg_targets(Y, std::span<const int>(labels).first(3), types); },
               "seg_targets", "3 labels for 4 points");
  expect_error([&] { model::seg_targets(Y, high, types); }, "seg_targets",
               "label 3 at point 2 but there are 2 parts");
  expect_error([&] { model::seg_targets(Y, negative, types); }, "seg_targets",
               "label -1 at point 1 but there are 2 parts");
  expect_error([&] { model::seg_targets(Y.leftCols(2), labels, types); }, "seg_targets",
               "Y is 4x2; pass N' × 3 points");
  const auto t = model::seg_targets(Y, labels, types);
  EXPECT_EQ(t.part(3), 2);
  EXPECT_EQ(t.movable(0, 0), 0.0);
}
