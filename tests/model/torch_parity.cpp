// Parity of the whole GMAP network with a libtorch re-implementation (tests/model/torch_gmap.hpp;
// Debian's libtorch-dev, a test oracle only). The weights go gmap → safetensors file (Gmap::save)
// → TensorMap → torch tensors by name, and the network is re-loaded from the same file, so both
// sides run the same (float-representable) weights. Patches and propagation neighbours come from
// gmap's cache (Gmap::Cache), so only the networks are compared. Compared: every output of MSFE
// + PFE (F), Seg-Net, Para-Net and Afford-Net, the BatchNorm running statistics after the
// forward, and the parameter gradients of a scalar loss Σ R ⊙ outputs (libtorch autograd vs
// SegNet::backward + ParaNet::backward + AffordNet::propose_backward/score_backward +
// Gmap::features_backward), with BatchNorm in training and in evaluation mode.
//
// Error measure: e = max|a − b| / (max|b| + floor), i.e. the largest difference relative to the
// tensor's own scale (elementwise relative errors are meaningless for gradient entries that
// cancel to ≈ 0). For gradients the floor is 1% of the largest gradient of the network (see
// run_parity: train-mode BatchNorm makes some gradients exactly zero).
// Tolerances:
//   - double (gmap Reference<double> vs libtorch double): 256·eps^(3/4) ≈ 4.7e-10. Both sides run
//     the same formulas in different summation orders; the deepest path (MiniPointNet, 1 to 4
//     ViT blocks, PFE, a head, and back) is about 30 layers, each adding a few ulps of O(1)
//     values, and train-mode BatchNorm over as few as 32 rows divides by batch standard
//     deviations that amplify them; measured: outputs ≤ 1.3e-14, gradients ≤ 2.2e-13 (the
//     latter on the ≈ 0 gradients under the 1% floor), so a wrong term (O(1)
//     relative) cannot pass.
//   - float (gmap Cpu<float> vs libtorch float): 4·eps_f^(1/2) ≈ 1.4e-3 for outputs and
//     16·eps_f^(1/2) ≈ 5.5e-3 for gradients. Each side rounds every layer to float (ε = 1.2e-7)
//     with its own GEMM blocking and exp/erf approximations (gmap's vectorized erf/exp are a
//     few ulps); through ~20 layers and a softmax these grow to 1e-5–1e-4 of the tensor scale,
//     and more in gradients, which pass back through every layer and through BatchNorm's batch
//     statistics. √ε is FCL's usual float tolerance; measured: outputs ≤ 1.3e-5, gradients
//     ≤ 1.2e-4 (tiny, train mode), so the multipliers leave a factor 40–100 (the worst errors
//     are printed on every run, the failing tensor's difference on failure).
#include "torch_gmap.hpp"
// torch first: its headers define macros that must not see Eigen's.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstring>
#include <filesystem>

#include "gmap/backend/reference.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/model/gmap.hpp"
#include "model_check.hpp"

namespace model = gmap::model;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_model::micro_config;
using gmap::test_model::random_cloud;
using gmap::test_torch::to_torch;
using gmap::test_torch::TorchGmap;

namespace {

using Md = gmap::RowMatrix<double>;

Md to_md(const torch::Tensor& t0) {
  torch::Tensor t = t0.detach().to(torch::kFloat64).contiguous().reshape({1, -1});
  Md m(1, t.size(1));
  std::memcpy(m.data(), t.data_ptr<double>(), sizeof(double) * std::size_t(m.size()));
  return m;
}
template <class Derived>
Md flat(const Eigen::MatrixBase<Derived>& a) {
  Md m = a.template cast<double>();
  return Eigen::Map<const Md>(m.data(), 1, m.size());
}

/// max|a − b| / (max|b| + floor) ≤ tol, printing both on failure.
template <class Derived>
void expect_near(const Eigen::MatrixBase<Derived>& a, const torch::Tensor& b,
                 const std::string& what, double tol, double floor, double* worst = nullptr) {
  const Md x = flat(a), y = to_md(b);
  ASSERT_EQ(x.size(), y.size()) << what << ": gmap has " << x.size() << " values, torch "
                                << y.size();
  const double diff = (x - y).cwiseAbs().maxCoeff(), scale = y.cwiseAbs().maxCoeff();
  const double e = diff / (scale + floor);
  if (worst) *worst = std::max(*worst, e);
  EXPECT_LE(e, tol) << what << ": max |gmap − torch| = " << diff << " at scale " << scale
                    << " (relative " << e << ", tolerance " << tol << ")";
}

/// Perturbs the initial weights so that no term is trivially zero or one: biases and norms'
/// affine parameters get noise, BatchNorm running statistics become non-trivial.
template <class Net>
void perturb(Net& net, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (auto& p : net.parameters()) {
    const bool bias = p.name.size() > 4 && p.name.compare(p.name.size() - 4, 4, "bias") == 0;
    const bool rv = p.name.find("running_var") != std::string::npos;
    const bool rm = p.name.find("running_mean") != std::string::npos;
    const bool norm_w = p.shape.size() == 1 && !bias && !rv && !rm;  // LayerNorm/BN weight
    for (Eigen::Index k = 0; k < p.value.size(); ++k) {
      auto& v = p.value.data()[k];
      using S = std::remove_reference_t<decltype(v)>;
      if (bias) v = S(0.1 * u(rng));
      if (norm_w) v = S(1 + 0.2 * u(rng));
      if (rv) v = S(1 + 0.5 * u(rng));
      if (rm) v = S(0.3 * u(rng));
    }
  }
}

struct Case {
  model::Config config;
  bool train = true;
  double tol_out = 0, tol_grad = 0, floor = 0;
  torch::Dtype dtype = torch::kFloat64;
  Eigen::Index n_points = 64, n_queries = 40;
  int grad_tensors = -1;  ///< compare every trainable gradient (−1) or this many, spread out
  bool torch_factored = false;  ///< libtorch computes the concatenation convs factored, as gmap
};

/// Runs gmap and libtorch on the same weights and geometry and compares everything.
template <class Scalar, class Backend>
void run_parity(const Case& k, std::uint64_t seed) {
  using Net = model::Gmap<Scalar, Backend>;
  using M = gmap::RowMatrix<Scalar>;
  const model::Config& c = k.config;
  const torch::Dtype dt = k.dtype;
  Net net(c, seed);
  perturb(net, seed + 1);
  // Round trip through a weights file: both networks read the file's values.
  const auto dir =
      std::filesystem::temp_directory_path() / ("gmap_torch_parity_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "weights.safetensors";
  net.save(path);
  net.load(path);
  const gmap::io::TensorMap state = gmap::io::read_safetensors(path);
  std::filesystem::remove_all(dir);
  net.train(k.train);
  TorchGmap tnet(c, state, dt, /*grad=*/true);
  tnet.train(k.train);
  tnet.factored(k.torch_factored);

  // Inputs: Y holds some points of X (exact hits of the propagation) and new ones.
  const M X = random_cloud<Scalar>(k.n_points, seed + 2);
  M Y(k.n_queries, 3);
  Y.topRows(k.n_queries / 2) = X.topRows(k.n_queries / 2);
  Y.bottomRows(k.n_queries - k.n_queries / 2) =
      random_cloud<Scalar>(k.n_queries - k.n_queries / 2, seed + 3);
  std::vector<int> labels(std::size_t(k.n_queries));
  for (std::size_t i = 0; i < labels.size(); ++i) labels[i] = int(i % 3);
  const std::vector<int> kappas{1, 2};
  const std::vector<Eigen::Index> points{3, k.n_queries - 5};
  const std::vector<int> action{1, 0};
  std::mt19937_64 rng(seed + 4);
  const Eigen::Index n = c.proposals;
  const M z = net.afford().sample_noise(2 * n, rng);

  // gmap forward.
  typename Net::Cache cache;
  const M F = net.features(X, Y, cache);
  const auto so = net.seg().forward(F, cache.seg);
  const auto po = net.para().forward(F, labels, kappas, cache.para);
  M Fp(2, c.feature_dim());
  for (int i = 0; i < 2; ++i) Fp.row(i) = F.row(points[std::size_t(i)]);
  typename model::AffordNet<Scalar, Backend>::ProposalCache pc;
  typename model::AffordNet<Scalar, Backend>::ScoreCache sc;
  const M R = net.afford().propose(Fp, z, action, pc);
  M R9(2, 9);
  R9 << R.row(0), R.row(n);  // score the first proposal of each point
  const M s = net.afford().score(Fp, R9, action, sc);

  // libtorch forward on gmap's patches and neighbours.
  const auto g = gmap::test_torch::geometry_from(c, cache, X, Y, dt);
  const auto tt = tnet.msfe(g);
  auto tF = tnet.pfe(g, tt);
  auto tso = tnet.seg(tF);
  auto tpo = tnet.para(tF, labels, kappas);
  auto tpoints = torch::tensor(std::vector<int64_t>(points.begin(), points.end()));
  auto tFp = tF.index_select(0, tpoints);
  auto tR = tnet.propose(tFp, to_torch(z, dt), action);
  auto ts = tnet.score(tFp, to_torch(R9, dt), action);

  // The propagation weights (recomputed in torch, exact hits included) against gmap's.
  for (std::size_t i = 0; i < c.scales.size(); ++i)
    expect_near(cache.pfe.props[i].weights,
                gmap::test_torch::propagation_weights(g.Y, g.centers[i], g.prop_indices[i]),
                "propagation weights " + std::to_string(i), k.tol_out, k.floor);
  // Outputs.
  double worst_out = 0, worst_grad = 0;
  for (std::size_t i = 0; i < c.scales.size(); ++i)
    expect_near(model::Msfe<Scalar, Backend>::tokens(cache.msfe, i), tt[i],
                "tokens " + std::to_string(i), k.tol_out, k.floor, &worst_out);
  expect_near(F, tF, "F", k.tol_out, k.floor, &worst_out);
  expect_near(*so.movable, tso.movable, "seg movable", k.tol_out, k.floor, &worst_out);
  expect_near(*so.part, tso.part, "seg part", k.tol_out, k.floor, &worst_out);
  expect_near(*so.offset, tso.offset, "seg offset", k.tol_out, k.floor, &worst_out);
  expect_near(*po.type_logit, tpo.type_logit, "para type", k.tol_out, k.floor, &worst_out);
  expect_near(*po.direction, tpo.direction, "para direction", k.tol_out, k.floor, &worst_out);
  expect_near(*po.position, tpo.position, "para position", k.tol_out, k.floor, &worst_out);
  expect_near(*po.state, tpo.state, "para state", k.tol_out, k.floor, &worst_out);
  expect_near(*po.range, tpo.range, "para range", k.tol_out, k.floor, &worst_out);
  expect_near(R, tR, "afford proposals", k.tol_out, k.floor, &worst_out);
  expect_near(s, ts, "afford score", k.tol_out, k.floor, &worst_out);

  // Running statistics after the forward (train mode updates them on both sides).
  {
    const auto after = net.state_dict(gmap::io::DType::F64);
    for (const auto& [name, t] : tnet.buffers) {
      if (name.find("num_batches") != std::string::npos) continue;
      Md v(1, Eigen::Index(after.at(name).values.size()));
      for (Eigen::Index i = 0; i < v.size(); ++i) v(0, i) = after.at(name).values[std::size_t(i)];
      expect_near(v, t, name, k.tol_out, k.floor, &worst_out);
    }
  }

  // Loss Σ R ⊙ outputs: gmap's backward against torch's autograd.
  auto rnd = [&](Eigen::Index r, Eigen::Index cc, std::uint64_t sd) {
    std::mt19937_64 gen(sd);
    std::uniform_real_distribution<double> u(-1, 1);
    M m(r, cc);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = Scalar(u(gen));
    return m;
  };
  const Eigen::Index q = k.n_queries;
  const M r_mov = rnd(q, 1, 20), r_part = rnd(q, c.part_classes, 21), r_off = rnd(q, 3, 22);
  model::ParaGrads<Scalar> pg{rnd(2, 1, 23), rnd(2, 3, 24), rnd(2, 3, 25), rnd(2, 1, 26),
                              rnd(2, 1, 27)};
  const M r_R = rnd(2 * n, 9, 28), r_s = rnd(2, 1, 29);
  net.zero_grad();
  M dF = net.seg().backward(r_mov, r_part, r_off, cache.seg);
  dF += net.para().backward(pg, cache.para);
  M dFp = net.afford().propose_backward(r_R, pc);
  dFp += net.afford().score_backward(r_s, sc);
  for (int i = 0; i < 2; ++i) dF.row(points[std::size_t(i)]) += dFp.row(i);
  net.features_backward(dF, cache);

  auto T = [&](const M& m) { return to_torch(m, dt); };
  auto loss = (tso.movable * T(r_mov)).sum() + (tso.part * T(r_part)).sum() +
              (tso.offset * T(r_off)).sum() + (tpo.type_logit * T(pg.type_logit)).sum() +
              (tpo.direction * T(pg.direction)).sum() + (tpo.position * T(pg.position)).sum() +
              (tpo.state * T(pg.state)).sum() + (tpo.range * T(pg.range)).sum() +
              (tR * T(r_R)).sum() + (ts * T(r_s)).sum();
  loss.backward();

  auto ps = net.parameters();
  std::vector<std::size_t> trainable;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps[i].trainable) trainable.push_back(i);
  std::size_t step = 1;
  if (k.grad_tensors > 0) step = std::max<std::size_t>(1, trainable.size() / k.grad_tensors);
  // Gradients that train-mode BatchNorm makes exactly zero (a Linear's bias before it; a shift
  // common to every row, e.g. the last LayerNorm's bias, whose tokens reach θ_conv only through
  // averages) come out of both sides as the rounding residue of cancelling sums. So a tensor's
  // scale is floored at 1% of the largest gradient anywhere: for those the test checks that both
  // sides are ≈ 0 at that scale, for the others the floor changes nothing.
  double global = 0;
  for (const auto& [name, t] : tnet.params)
    if (t.grad().defined()) global = std::max(global, t.grad().abs().max().template item<double>());
  const double grad_floor = std::max(k.floor, 1e-2 * global);
  int compared = 0;
  for (std::size_t t = 0; t < trainable.size(); t += step) {
    const auto& p = ps[trainable[t]];
    auto it = tnet.params.find(p.name);
    ASSERT_TRUE(it != tnet.params.end()) << "torch has no " << p.name;
    ASSERT_TRUE(it->second.grad().defined()) << "torch has no gradient for " << p.name;
    expect_near(p.grad, it->second.grad(), "gradient of " + p.name, k.tol_grad, grad_floor,
                &worst_grad);
    ++compared;
  }
  EXPECT_GT(compared, 0);
  std::cout << "  [" << (dt == torch::kFloat64 ? "double" : "float") << ", "
            << (k.train        ? "train"
                : c.cloud_norm ? "eval, cloud_norm"
                               : "eval, running")
            << ", " << (c.token_merge ? "merge" : "independent")
            << "] worst relative error: outputs " << worst_out << ", " << compared << " gradients "
            << worst_grad << "\n";
}

const double kTolDouble = 256 * gmap::tol<double>::eps_34();
const double kTolFloat = 4 * gmap::tol<float>::eps_12();
const double kTolFloatGrad = 16 * gmap::tol<float>::eps_12();

}  // namespace

// (train, token_merge, cloud_norm): evaluation mode with running statistics and with each
// cloud's own (Config::cloud_norm).
class TorchParityDouble : public ::testing::TestWithParam<std::tuple<bool, bool, bool>> {};

TEST_P(TorchParityDouble, MicroAllOutputsAndGradients) {
  Case k;
  k.config = micro_config();
  k.config.token_merge = std::get<1>(GetParam());
  k.config.cloud_norm = std::get<2>(GetParam());
  k.train = std::get<0>(GetParam());
  k.tol_out = k.tol_grad = kTolDouble;
  k.floor = 1e-12;
  k.dtype = torch::kFloat64;
  // gmap (whose concatenation convs are factored) against libtorch's literal form, then against
  // libtorch's factored form: the algebra holds both ways.
  run_parity<double, Reference>(k, 31);
  k.torch_factored = true;
  run_parity<double, Reference>(k, 31);
}

INSTANTIATE_TEST_SUITE_P(TrainEvalMergeIndependent, TorchParityDouble,
                         ::testing::Combine(::testing::Bool(), ::testing::Bool(),
                                            ::testing::Bool()));

TEST(TorchParityFloat, MicroCpuTrainAndEval) {
  for (int mode : {0, 1, 2}) {  // train; eval with the cloud's statistics; eval with running ones
    Case k;
    k.config = micro_config();
    k.train = mode == 0;
    k.config.cloud_norm = mode != 2;
    k.tol_out = kTolFloat;
    k.tol_grad = kTolFloatGrad;
    k.floor = 1e-6;
    k.dtype = torch::kFloat32;
    run_parity<float, Cpu>(k, 41);
  }
}

// Config::tiny() (2048-point sizes, widths 128, depth 4) in float: forward of everything and
// eight gradient tensors spread over the network, training and evaluation mode.
TEST(TorchParityFloat, TinyCpuForwardAndSomeGradients) {
  for (bool train : {true, false}) {
    Case k;
    k.config = model::Config::tiny();
    k.train = train;
    k.tol_out = kTolFloat;
    k.tol_grad = kTolFloatGrad;
    k.floor = 1e-6;
    k.dtype = torch::kFloat32;
    k.n_points = k.config.points;
    k.n_queries = 600;
    k.grad_tensors = 8;
    run_parity<float, Cpu>(k, 51);
  }
}
