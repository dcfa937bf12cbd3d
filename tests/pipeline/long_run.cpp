// Long runs (issue 19): gmap::Pipeline with the learned policies run 10 000 times on varying
// clouds keeps a flat resident set (RSS after a warm-up and at the end, from /proc/self/statm;
// growth beyond a few MiB fails), and GMAP's inference (trunk features, Seg-Net, Para-Net,
// Afford-Net proposals and scores) makes no heap allocation once its caches have seen the size:
// every malloc-family call of the process is counted by the hooks below (glibc exports the
// __libc_* originals), so Eigen, std::vector and the thread pool are all seen.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "malloc_counter.hpp"
#include "model/mesh_sample.hpp"
#include "model/model_check.hpp"

namespace {

using Net = gmap::model::Gmap<float>;
using M = gmap::RowMatrix<float>;

// Resident set size in bytes (/proc/self/statm's second field, in pages).
long rss_bytes() {
  std::ifstream in("/proc/self/statm");
  long size = 0, resident = 0;
  in >> size >> resident;
  return resident * long(::sysconf(_SC_PAGESIZE));
}

// A small network (fast enough for 10 000 runs) whose segmentation finds parts on cabinets.
gmap::model::Config long_run_config() {
  gmap::model::Config c = gmap::test_model::micro_config();
  c.points = 256;
  c.scales = {{32, 16, 16}, {16, 8, 16}, {8, 4, 16}};
  c.min_instance_points = 8;
  return c;
}

}  // namespace

TEST(LongRun, InferenceAllocatesNothingInSteadyState) {
  const gmap::model::Config c = long_run_config();
  Net net(c, 1);
  net.train(false);
  const M X = gmap::test_model::random_cloud<float>(c.points, 2);
  std::vector<int> labels(std::size_t(c.points)), kappas{1}, action{0, 1}, action_all;
  for (Eigen::Index i = 0; i < c.points; ++i) labels[std::size_t(i)] = X(i, 0) > 0.3f ? 1 : 0;
  for (int i = 0; i < 2; ++i)
    for (Eigen::Index j = 0; j < c.proposals; ++j) action_all.push_back(action[std::size_t(i)]);
  std::mt19937_64 rng(3);
  const M z = net.afford().sample_noise(2 * c.proposals, rng);
  M Fp(2, c.feature_dim()), Fp_all(2 * c.proposals, c.feature_dim());
  Net::Cache cache;
  gmap::model::AffordNet<float>::ProposalCache pc;
  gmap::model::AffordNet<float>::ScoreCache sc;
  float sink = 0;
  auto inference = [&] {
    const M& F = net.features(X, X, cache);
    const auto so = net.seg().forward(F, cache.seg);
    const auto po = net.para().forward(F, labels, kappas, cache.para);
    Fp.row(0) = F.row(3);
    Fp.row(1) = F.row(7);
    const M& R = net.afford().propose(Fp, z, action, pc);
    for (Eigen::Index r = 0; r < Fp_all.rows(); ++r) Fp_all.row(r) = Fp.row(r / c.proposals);
    const M& s = net.afford().score(Fp_all, R, action_all, sc);
    sink += (*so.part)(0, 0) + (*po.direction)(0, 0) + s(0, 0);
  };
  // Two warm-up calls: the first sizes every cache (and starts the thread pool); buffers that
  // layers swap between their caches instead of copying reach their final owners on the second.
  inference();
  inference();
  EXPECT_GT(gmap::test::allocations_of([] {
              std::vector<int> v(3);
              EXPECT_EQ(v[0], 0);
            }),
            0)
      << "the counter does not see allocations";
  for (int round = 0; round < 5; ++round)
    EXPECT_EQ(gmap::test::allocations_of(inference), 0) << round;
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(LongRun, TenThousandPipelineRunsKeepMemoryFlat) {
  using Pipe = gmap::Pipeline<float, gmap::GmapPerception<float>, gmap::GmapAffordance<float>>;
  auto net = std::make_shared<Net>(long_run_config(), 4);
  Pipe pipe(gmap::GmapPerception<float>(net), gmap::GmapAffordance<float>(net, 4, 1));
  // Varying clouds: 8 objects of 4 categories, each run moved by a random rigid motion and
  // jittered, under one of four commands.
  const gmap::scene::Category cats[] = {
      gmap::scene::Category::storage_furniture, gmap::scene::Category::microwave,
      gmap::scene::Category::refrigerator, gmap::scene::Category::table};
  std::vector<gmap::PointCloud<float>> objects;
  for (int k = 0; k < 8; ++k)
    objects.push_back(gmap::test_model::mesh_sample(cats[k % 4], std::uint64_t(k), 600 + 50 * k)
                          .points.cast<float>());
  const gmap::Command commands[] = {
      gmap::Command::parse("open the door to 80%"), gmap::Command::parse("open the drawer to 50%"),
      gmap::Command::parse("close by 20%"), gmap::Command::parse("open")};
  std::mt19937 rng(5);
  std::normal_distribution<float> jitter(0.f, 0.002f);
  std::uniform_real_distribution<float> angle(-0.4f, 0.4f);
  gmap::PointCloud<float> cloud;
  int returned = 0, refused = 0, planned = 0;
  auto one_run = [&](int i) {
    const auto& o = objects[std::size_t(i) % objects.size()];
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf(angle(rng), Eigen::Vector3f::UnitY()).toRotationMatrix();
    cloud = (o * R.transpose()).rowwise() + Eigen::RowVector3f(0.f, 0.f, 2.f);
    for (Eigen::Index r = 0; r < cloud.rows(); ++r)
      for (int c = 0; c < 3; ++c) cloud(r, c) += jitter(rng);
    try {
      const auto res = pipe.run(cloud, commands[i % 4]);
      ++returned;
      planned += res.found;
    } catch (const gmap::runtime_error&) {
      ++refused;  // no part matches the command, or the part is already there
    }
  };
  constexpr int kWarmup = 200, kRuns = 10000;
  for (int i = 0; i < kWarmup; ++i) one_run(i);
  const long rss0 = rss_bytes();
  for (int i = kWarmup; i < kRuns; ++i) one_run(i);
  const long rss1 = rss_bytes();
  std::printf("%d runs: %d returned (%d planned), %d refused; RSS %.1f → %.1f MiB\n", kRuns,
              returned, planned, refused, rss0 / 1048576.0, rss1 / 1048576.0);
  EXPECT_EQ(returned + refused, kRuns);
  EXPECT_GE(returned, kRuns / 10) << "the pipeline rarely got past part selection";
  // glibc keeps freed blocks for reuse, so a loop without a leak stays within a few MiB of its
  // warm-up level; 10 000 runs leaking even 1 KiB each would add 10 MiB.
  EXPECT_LT(rss1 - rss0, 6L << 20) << "resident memory grew by " << (rss1 - rss0) / 1024 << " KiB";
}
