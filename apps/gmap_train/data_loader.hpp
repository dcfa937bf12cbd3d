/// @file
/// gmap-train's data: GMAP-layout datasets (gmap-data generate/render) listed by split,
/// augmented with labels kept right, and prepared on a background thread in an order that is a
/// pure function of (seed, step), so a resumed run sees exactly the batches an uninterrupted one
/// would.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/geometry/normalize.hpp"
#include "gmap/io/dataset.hpp"
#include "gmap/model/objectives.hpp"

namespace gmap_train {

using Mf = gmap::RowMatrix<float>;

/// Sample folders of the given split ("train", "val", "test" or "all") of each dataset folder;
/// a folder written `DIR@SPLIT` uses SPLIT instead (e.g. real training objects with @all).
/// @throws gmap::runtime_error for a folder without the split file or a listed sample missing
inline std::vector<std::filesystem::path> list_samples(const std::vector<std::string>& dirs,
                                                       const std::string& default_split) {
  std::vector<std::filesystem::path> out;
  for (const auto& entry : dirs) {
    const auto at = entry.rfind('@');
    const std::filesystem::path dir(at == std::string::npos ? entry : entry.substr(0, at));
    const std::string split = at == std::string::npos ? default_split : entry.substr(at + 1);
    std::vector<std::string> names;
    if (split == "all") {
      for (const char* s : {"train", "val", "test"}) {
        if (!std::filesystem::exists(dir / (std::string(s) + ".txt"))) continue;
        for (auto& n : gmap::io::read_split(dir / (std::string(s) + ".txt"))) names.push_back(n);
      }
    } else {
      const auto f = dir / (split + ".txt");
      if (!std::filesystem::exists(f))
        gmap::detail::raise<gmap::runtime_error>("list_samples", f.string(),
                                                 " does not exist; pass a folder written by "
                                                 "gmap-data (with train/val/test.txt)");
      names = gmap::io::read_split(f);
    }
    for (const auto& n : names) {
      if (!std::filesystem::exists(dir / n / "point_cloud.npy"))
        gmap::detail::raise<gmap::runtime_error>("list_samples", (dir / n).string(),
                                                 " is listed in the split but has no "
                                                 "point_cloud.npy; regenerate the dataset");
      out.push_back(dir / n);
    }
  }
  return out;
}

/// The samples whose joint_params.json category is one of `categories` (comma separated, as
/// the files spell them: "StorageFurniture", "Microwave"); all of them when it is empty.
/// @throws gmap::runtime_error for an unreadable sample or when no sample is left
inline std::vector<std::filesystem::path> filter_categories(
    std::vector<std::filesystem::path> samples, const std::string& categories) {
  if (categories.empty()) return samples;
  std::vector<std::filesystem::path> out;
  std::set<std::string> seen;
  for (auto& s : samples) {
    const std::string c = gmap::io::read_sample(s).category;
    seen.insert(c);
    if (("," + categories + ",").find("," + c + ",") != std::string::npos)
      out.push_back(std::move(s));
  }
  if (out.empty()) {
    std::string have;
    for (const auto& c : seen) have += (have.empty() ? "" : ",") + c;
    gmap::detail::raise<gmap::runtime_error>("filter_categories", "no sample of --categories ",
                                             categories, "; the data has ", have);
  }
  return out;
}

/// Augmentation settings (all label-preserving).
struct Augment {
  bool enabled = true;
  double rotate_up = 3.14159265358979;  ///< uniform rotation about the camera's up axis, ± rad
  double scale = 0.1;                   ///< per-axis scale in [1 − s, 1 + s]
  double jitter = 0.002;                ///< Gaussian point noise σ (m), clipped at 3σ
  double dropout = 0.15;                ///< up to this fraction of points dropped, then refilled
};

/// One training example, in the normalized frame the network sees.
struct Example {
  Mf Y;  ///< N × 3 normalized points (also the MSFE input)
  gmap::NormalizeResult<float> frame;
  std::vector<int> labels;  ///< N instance labels
  std::vector<int> kappas;  ///< the parts with points
  gmap::model::SegTargets<float> seg;
  gmap::model::ParaTargets<float> para;
  std::vector<gmap::Joint<float>> joints;  ///< of `kappas`, in the augmented cloud's frame
  /// The camera centre (the sample's frame is the camera's) in the augmented cloud's frame.
  Eigen::Vector3d viewpoint = Eigen::Vector3d::Zero();
};

/// Reads a sample, augments it with `rng` and resamples it to `points`.
inline Example make_example(const gmap::io::SampleRecord& r, Eigen::Index points,
                            const gmap::model::Config& config, const Augment& aug,
                            std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Index n = r.points.rows();
  if (n < 1 || Eigen::Index(r.seg_label.size()) != n)
    gmap::detail::raise<gmap::runtime_error>("make_example", "sample ", r.instance, " has ", n,
                                             " points and ", r.seg_label.size(), " labels");
  // Which points: keep a random fraction, then draw N (without replacement while possible).
  std::vector<Eigen::Index> keep(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) keep[std::size_t(i)] = i;
  std::shuffle(keep.begin(), keep.end(), rng);
  std::size_t kept = keep.size();
  if (aug.enabled)
    kept = std::max<std::size_t>(1, std::size_t(double(kept) * (1.0 - aug.dropout * u(rng))));
  std::vector<Eigen::Index> pick(static_cast<std::size_t>(points));
  for (Eigen::Index i = 0; i < points; ++i)
    pick[std::size_t(i)] =
        keep[std::size_t(i) < kept ? std::size_t(i) : std::size_t(u(rng) * double(kept)) % kept];
  // The affine map x ↦ A (x − c) + c about the centroid c (rotation about y, per-axis scale).
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  if (aug.enabled) {
    const double a = (2 * u(rng) - 1) * aug.rotate_up;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
    Eigen::Vector3d s;
    for (int k = 0; k < 3; ++k) s[k] = 1 + aug.scale * (2 * u(rng) - 1);
    A = s.asDiagonal() * R;
  }
  const Eigen::Vector3d c = r.points.cast<double>().colwise().mean().transpose();
  std::normal_distribution<double> g(0.0, aug.jitter);
  Mf P(points, 3);
  Example ex;
  ex.viewpoint = A * (-c) + c;
  ex.labels.resize(std::size_t(points));
  for (Eigen::Index i = 0; i < points; ++i) {
    const Eigen::Index s = pick[std::size_t(i)];
    Eigen::Vector3d p = A * (r.points.row(s).cast<double>().transpose() - c) + c;
    if (aug.enabled && aug.jitter > 0)
      for (int k = 0; k < 3; ++k) p[k] += std::clamp(g(rng), -3 * aug.jitter, 3 * aug.jitter);
    P.row(i) = p.cast<float>().transpose();
    ex.labels[std::size_t(i)] = int(r.seg_label[std::size_t(s)]);
  }
  // Parts: labels are 1..K in the record's order (PartRecord::label).
  std::vector<gmap::JointType> types(r.parts.size(), gmap::JointType::revolute);
  std::vector<gmap::Joint<float>> all(r.parts.size());
  for (const auto& part : r.parts) {
    if (part.label < 1 || std::size_t(part.label) > r.parts.size())
      gmap::detail::raise<gmap::runtime_error>("make_example", "sample ", r.instance,
                                               " has a part labelled ", part.label);
    gmap::Joint<double> j = part.joint<double>();
    const Eigen::Vector3d d = A * j.axis;  // a line maps to a line under an affine map
    if (j.type == gmap::JointType::prismatic) j.range *= d.norm();
    j.axis = d.normalized();
    j.origin = A * (j.origin - c) + c;
    types[std::size_t(part.label - 1)] = j.type;
    all[std::size_t(part.label - 1)] = j.cast<float>();
  }
  for (int& l : ex.labels)
    if (l < 0 || std::size_t(l) > r.parts.size()) l = 0;
  gmap::normalize(P, ex.frame);
  ex.Y = ex.frame.points;
  ex.seg = gmap::model::seg_targets(ex.Y, ex.labels, types);
  std::vector<Eigen::Index> count(r.parts.size() + 1, 0);
  for (int l : ex.labels) ++count[std::size_t(l)];
  for (std::size_t k = 1; k <= r.parts.size(); ++k)
    if (count[k] >= 8) {  // Para-Net needs a visible part
      ex.kappas.push_back(int(k));
      ex.joints.push_back(all[k - 1]);
    }
  ex.para = gmap::model::para_targets<float>(ex.joints, ex.frame, config);
  return ex;
}

/// A stream of examples for steps [start, ∞) of a run: step t, slot b takes the sample at
/// position t·B + b of an endless sequence of epochs, each a shuffle seeded by (seed, epoch), and
/// augments it with an RNG seeded by (seed, t·B + b). One background thread reads ahead.
class Loader {
 public:
  Loader(std::vector<std::filesystem::path> samples, Eigen::Index batch,
         const gmap::model::Config& config, Augment aug, std::uint64_t seed, std::int64_t start)
      : samples_(std::move(samples)),
        batch_(batch),
        config_(config),
        aug_(aug),
        seed_(seed),
        next_(start * batch) {
    if (samples_.empty())
      gmap::detail::raise<gmap::invalid_argument>("Loader", "no samples; check --data and --split");
    worker_ = std::thread([this] { run(); });
  }
  ~Loader() {
    {
      std::lock_guard<std::mutex> l(m_);
      stop_ = true;
    }
    cv_.notify_all();
    worker_.join();
  }
  /// The next step's B examples (blocks until ready).
  /// @throws gmap::runtime_error if a sample could not be read (the message names it)
  std::vector<Example> next_batch() {
    std::vector<Example> out;
    for (Eigen::Index b = 0; b < batch_; ++b) {
      std::unique_lock<std::mutex> l(m_);
      cv_.wait(l, [&] { return !queue_.empty() || !error_.empty(); });
      if (!error_.empty()) gmap::detail::raise<gmap::runtime_error>("Loader", error_);
      out.push_back(std::move(queue_.front()));
      queue_.pop_front();
      cv_.notify_all();
    }
    return out;
  }
  /// The sample index of stream position i.
  std::size_t sample_at(std::int64_t i) const {
    const std::int64_t n = std::int64_t(samples_.size());
    const std::int64_t epoch = i / n;
    std::vector<std::size_t> order(samples_.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::mt19937_64 rng(gmap_seed(seed_, std::uint64_t(epoch), 1));
    std::shuffle(order.begin(), order.end(), rng);
    return order[std::size_t(i % n)];
  }
  static std::uint64_t gmap_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
    std::uint64_t x =
        seed * 0x9E3779B97F4A7C15ull ^ (a + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull ^ b;
    x ^= x >> 31;
    return x * 0x94D049BB133111EBull;
  }

 private:
  void run() {
    while (true) {
      {
        std::unique_lock<std::mutex> l(m_);
        cv_.wait(l, [&] { return stop_ || queue_.size() < std::size_t(2 * batch_); });
        if (stop_) return;
      }
      const std::int64_t i = next_++;
      const auto& path = samples_[sample_at(i)];
      bool failed = false;
      try {
        const gmap::io::SampleRecord r = gmap::io::read_sample(path);
        std::mt19937_64 rng(gmap_seed(seed_, std::uint64_t(i), 2));
        Example ex = make_example(r, config_.points, config_, aug_, rng);
        std::lock_guard<std::mutex> l(m_);
        queue_.push_back(std::move(ex));
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> l(m_);
        error_ = "cannot read the sample " + path.string() + " (" + e.what() +
                 "); regenerate it or drop it from the split file";
        failed = true;
      }
      cv_.notify_all();
      if (failed) return;  // error_ is read under the lock only
    }
  }

  std::vector<std::filesystem::path> samples_;
  Eigen::Index batch_;
  gmap::model::Config config_;
  Augment aug_;
  std::uint64_t seed_;
  std::int64_t next_;
  std::deque<Example> queue_;
  std::string error_;
  bool stop_ = false;
  std::mutex m_;
  std::condition_variable cv_;
  std::thread worker_;
};

}  // namespace gmap_train
