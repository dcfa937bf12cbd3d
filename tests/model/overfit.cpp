// The overfit test that must fail if learning is broken: GMAP's trunk with Seg-Net and Para-Net
// trained jointly by AdamW on 4 generated samples reaches ≥ 99% point accuracy (movability and
// part class, evaluation mode) and a Para-Net axis error below 2° on every part, within a
// bounded number of steps (seconds on 2 cores). Untrained, the same measures are far off, which
// the test also checks, so passing means the networks learned.
#include <gtest/gtest.h>

#include <cmath>

#include "gmap/model/gmap.hpp"
#include "gmap/model/objectives.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "mesh_sample.hpp"

namespace model = gmap::model;
using gmap::test_model::MeshSample;
using Mf = gmap::RowMatrix<float>;

namespace {

model::Config overfit_config() {
  model::Config c;
  c.points = 512;
  c.scales = {{64, 16, 64}, {32, 8, 64}, {8, 8, 64}};
  c.depth = 2;
  c.heads = 4;
  c.pointnet_a = 32;
  c.pointnet_b = 64;
  c.pointnet_c = 128;
  c.pos_hidden = 32;
  c.pfe_dims = {128, 64};
  c.head_hidden = 64;
  return c;
}

struct Prepared {
  Mf Y;  // normalized
  gmap::NormalizeResult<float> frame;
  std::vector<int> labels, kappas;
  model::SegTargets<float> seg;
  model::ParaTargets<float> para;
};

Prepared prepare(const MeshSample& s, const model::Config& c) {
  Prepared p;
  gmap::normalize(s.points.cast<float>().eval(), p.frame);
  p.Y = p.frame.points;
  p.labels = s.labels;
  p.seg = model::seg_targets(p.Y, p.labels, s.types);
  std::vector<gmap::Joint<float>> joints;
  for (std::size_t k = 0; k < s.joints.size(); ++k) {
    p.kappas.push_back(int(k) + 1);
    joints.push_back(s.joints[k].cast<float>());
  }
  p.para = model::para_targets<float>(joints, p.frame, c);
  return p;
}

struct Scores {
  double accuracy = 1;      // the worst sample's point accuracy (τ and γ both right)
  double axis_degrees = 0;  // the worst part's axis angle
};

Scores evaluate(model::Gmap<float>& net, std::vector<Prepared>& data, bool train_mode = false) {
  net.train(train_mode);
  Scores r;
  model::Gmap<float>::Cache cache;
  for (auto& d : data) {
    const Mf& F = net.features(d.Y, d.Y, cache);
    const auto s = net.seg().forward(F, cache.seg);
    Eigen::Index right = 0;
    for (Eigen::Index i = 0; i < d.Y.rows(); ++i) {
      Eigen::Index cls = 0;
      s.part->row(i).maxCoeff(&cls);
      const bool mov = (*s.movable)(i, 0) > 0;
      right += (mov == (d.seg.movable(i, 0) > 0.5f)) && cls == d.seg.part(i);
    }
    r.accuracy = std::min(r.accuracy, double(right) / double(d.Y.rows()));
    const auto o = net.para().forward(F, d.labels, d.kappas, cache.para);
    for (Eigen::Index b = 0; b < o.direction->rows(); ++b) {
      const double c =
          std::clamp(double(o.direction->row(b).dot(d.para.joint.direction.row(b))), -1.0, 1.0);
      r.axis_degrees = std::max(r.axis_degrees, std::acos(c) * 180.0 / M_PI);
    }
  }
  return r;
}

}  // namespace

TEST(Overfit, SegNetAndParaNetLearnFourSamples) {
  const model::Config c = overfit_config();
  std::vector<Prepared> data;
  const gmap::scene::Category cats[] = {
      gmap::scene::Category::storage_furniture, gmap::scene::Category::microwave,
      gmap::scene::Category::storage_furniture, gmap::scene::Category::dishwasher};
  for (int i = 0; i < 4; ++i)
    data.push_back(prepare(gmap::test_model::mesh_sample(cats[i], 11 + i, c.points), c));
  for (const auto& d : data) ASSERT_FALSE(d.kappas.empty());

  model::Gmap<float> net(c, 1);
  const Scores before = evaluate(net, data);
  EXPECT_LT(before.accuracy, 0.9) << "an untrained network should not already be right";
  EXPECT_GT(before.axis_degrees, 10.0);

  gmap::nn::AdamWOptions opt;
  opt.lr = 2e-3;
  opt.weight_decay = 0;
  gmap::nn::AdamW<float> adamw(net.parameters(), opt);
  model::Gmap<float>::Cache cache;
  const int max_steps = 400;
  int steps = 0;
  Scores after;
  for (; steps < max_steps; ++steps) {
    if (steps % 10 == 9) {
      after = evaluate(net, data);
      std::printf("step %d: accuracy %.4f, worst axis %.2f deg\n", steps, after.accuracy,
                  after.axis_degrees);
      if (after.accuracy >= 0.99 && after.axis_degrees < 2.0) break;
    }
    net.train(true);
    net.zero_grad();
    for (auto& d : data) {  // one AdamW step per pass over the 4 samples
      const Mf& F = net.features(d.Y, d.Y, cache);
      const auto so = net.seg().forward(F, cache.seg);
      const auto sl = model::seg_loss(so, d.seg);
      Mf dF = net.seg().backward(sl.dmovable, sl.dpart, sl.doffset, cache.seg);
      const auto po = net.para().forward(F, d.labels, d.kappas, cache.para);
      const auto pl = model::para_loss(po, d.para);
      dF += net.para().backward(pl.grad, cache.para);
      net.features_backward(dF, cache);
    }
    adamw.step();
  }
  after = evaluate(net, data);
  std::printf("overfit: %d steps, accuracy %.4f -> %.4f, worst axis %.2f -> %.2f deg\n", steps,
              before.accuracy, after.accuracy, before.axis_degrees, after.axis_degrees);
  EXPECT_GE(after.accuracy, 0.99);
  EXPECT_LT(after.axis_degrees, 2.0);
}
