// gmap::model: Config round trips, the finite-difference gradients of the whole trunk with each
// head (Seg-Net, Para-Net, Afford-Net), weights files with their config, perceive()'s contract,
// and every bad input's error.
#include "gmap/model/gmap.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "error_check.hpp"
#include "gmap/backend/reference.hpp"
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
  EXPECT_THROW(model::Config::parse("depth=x"), gmap::invalid_argument);
  EXPECT_THROW(model::Config::parse("colour=3"), gmap::invalid_argument);
  model::Config c = model::Config::tiny();
  c.heads = 5;  // does not divide 128
  EXPECT_THROW(c.validate(), gmap::invalid_argument);
  c = model::Config::tiny();
  c.scales[1].centers = 1000;  // more than the previous scale
  EXPECT_THROW(model::Gmap<float> g(c), gmap::invalid_argument);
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
