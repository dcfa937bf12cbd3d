/// @file
/// gmap::model::Gmap: the whole GMAP network (paper Fig. 2): one MSFE + PFE trunk shared by
/// Seg-Net, Para-Net and Afford-Net (the paper transfers the trunk from Seg-Net to Para-Net),
/// with named weights, safetensors files that carry their Config, and `perceive(cloud)`.
///
/// Depends on gmap/pipeline/perception.hpp for the Perception value type only (Eigen-only).
/// Thread safety: a Gmap keeps its inference workspace (segment(), perceive()), so one instance
/// serves one thread at a time; load one per thread (tests/concurrency/pipeline.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <filesystem>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/geometry/farthest_point_sampling.hpp"
#include "gmap/geometry/normalize.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/model/afford_net.hpp"
#include "gmap/model/config.hpp"
#include "gmap/model/instance_grouping.hpp"
#include "gmap/model/msfe.hpp"
#include "gmap/model/para_net.hpp"
#include "gmap/model/pfe.hpp"
#include "gmap/model/seg_net.hpp"
#include "gmap/nn/init.hpp"
#include "gmap/nn/state_dict.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap::model {

/// The `__metadata__["gmap.format"]` of a GMAP weights file.
inline constexpr const char* weights_format = "gmap.model.v1";

/// What Gmap::segment returns: labels of every input point, the instances' classes and the
/// point features (what Para-Net and Afford-Net read).
template <class Scalar>
struct SegmentationOutput {
  std::vector<int> part_label;    ///< #P labels: 0 static, k ≥ 1 instance k
  std::vector<int> part_class;    ///< per instance: γ class (1 revolute part, 2 prismatic part)
  RowMatrix<Scalar> features;     ///< #P × D point features F (eq. 6)
  NormalizeResult<Scalar> frame;  ///< the normalization (eq. 1) of the cloud
};

/// GMAP (Fig. 2): F = PFE(Y; MSFE(X)) for N sampled points X and the dense points Y, then
/// Seg-Net (eq. 7), Para-Net (eq. 9–10) and Afford-Net (eq. 14, 16) on F.
/// Parameter names: `msfe.*`, `pfe.*`, `seg.*`, `para.*`, `afford.*` (see each module).
/// \code
///   gmap::model::Gmap<float> net(gmap::model::Config::tiny(), /*seed=*/0);
///   net.load("data/weights/gmap-tiny.safetensors");
///   gmap::Perception<float> p = net.perceive(cloud);   // #P × 3, any #P ≥ the first scale's m
/// \endcode
template <class Scalar, class Backend = backend::Cpu>
class Gmap {
 public:
  using Matrix = RowMatrix<Scalar>;
  /// Everything one trunk forward keeps (the caller owns it for training; perceive uses its own).
  struct Cache {
    typename Msfe<Scalar, Backend>::Cache msfe;
    typename Pfe<Scalar, Backend>::Cache pfe;
    typename SegNet<Scalar, Backend>::Cache seg;
    typename ParaNet<Scalar, Backend>::Cache para;
    std::vector<Matrix> dtokens;
    std::vector<const Matrix*> centers, tokens;
  };

  /// A network with weights initialised from `seed` (truncated normal σ = 0.02 for the
  /// encoders' weights as ViT/Point-MAE, Xavier uniform for the other weights, zero biases,
  /// unit norms), in evaluation mode.
  /// @throws gmap::invalid_argument for a bad config
  explicit Gmap(const Config& config, std::uint64_t seed = 0)
      : config_(config), msfe_(config), pfe_(config), seg_(config), para_(config), afford_(config) {
    msfe_.set_prefix("msfe.");
    pfe_.set_prefix("pfe.");
    seg_.set_prefix("seg.");
    para_.set_prefix("para.");
    afford_.set_prefix("afford.");
    initialize(seed);
  }

  /// Re-initialises every trainable weight from `seed` (see the constructor).
  void initialize(std::uint64_t seed) {
    auto ps = parameters();
    std::uint64_t k = 0;
    for (auto& p : ps) {
      ++k;
      if (!p.trainable || p.shape.size() < 2) continue;
      const std::uint64_t s = seed * 0x9E3779B97F4A7C15ull + k;
      if (p.name.find("encoders.") != std::string::npos)
        nn::trunc_normal(p, 0.0, 0.02, -0.04, 0.04, s);
      else
        nn::xavier_uniform(p, 1.0, s);
    }
  }

  /// Reads a weights file saved by save() (or gmap-train), checking its `gmap.config` metadata
  /// against this network's config first.
  /// @throws gmap::runtime_error for an unreadable file, a file of another config ("saved for
  ///   <config> but this network is <config>") or, without metadata, the first missing,
  ///   unexpected or mis-shaped tensor with both shapes (load_state_dict's report)
  void load(const std::filesystem::path& path) {
    io::Metadata meta;
    const io::TensorMap t = io::read_safetensors(path, &meta);
    auto it = meta.find("gmap.config");
    if (it != meta.end()) {
      Config saved;
      try {
        saved = Config::parse(it->second);
      } catch (const invalid_argument& e) {
        detail::raise<runtime_error>("Gmap::load", path.string(), ": bad gmap.config metadata (",
                                     e.what(), ")");
      }
      if (!(saved == config_))
        detail::raise<runtime_error>(
            "Gmap::load", path.string(), " was saved for config {", saved.to_string(),
            "} but this network is {", config_.to_string(),
            "}; construct it with Gmap::from_file(path) or Config::parse of that string");
    }
    load(t);
  }
  /// Loads every parameter and buffer by name (strict: nothing missing, unexpected or
  /// mis-shaped; on error nothing is assigned).
  /// @throws gmap::runtime_error naming the first mismatched tensor with both shapes, then the
  ///   whole report
  void load(const io::TensorMap& tensors) {
    auto ps = parameters();
    // Classify first (in parameter order), so that on any problem nothing is assigned.
    std::string first;
    std::size_t problems = 0;
    std::set<std::string> names;
    for (const auto& p : ps) {
      names.insert(p.name);
      auto it = tensors.find(p.name);
      std::string what;
      if (it == tensors.end())
        what = "tensor '" + p.name + "' is missing";
      else if (!detail::state_dict_shapes_match(p.shape, it->second.shape))
        what = "tensor '" + p.name + "' has shape " + detail::shape_string(it->second.shape) +
               " but the network expects " + detail::shape_string(p.shape);
      if (!what.empty() && problems++ == 0) first = what;
    }
    for (const auto& [name, t] : tensors)
      if (!names.count(name) && problems++ == 0)
        first = "tensor '" + name + "' is not a parameter of this network";
    if (problems)
      detail::raise<runtime_error>("Gmap::load", first, " (", problems,
                                   " problems in all); the weights are for another config: "
                                   "build the network from the file's gmap.config "
                                   "(Gmap::from_file)");
    nn::load_state_dict(ps, tensors, nn::LoadMode::Strict);
  }
  /// A network built from a weights file's `gmap.config` metadata, with its weights.
  /// @throws gmap::runtime_error for a file without gmap.config or with one that does not parse,
  ///   or the errors of load()
  static Gmap from_file(const std::filesystem::path& path) {
    io::Metadata meta;
    io::read_safetensors(path, &meta);
    auto it = meta.find("gmap.config");
    if (it == meta.end())
      detail::raise<runtime_error>("Gmap::from_file", path.string(),
                                   " has no gmap.config metadata; construct Gmap with its Config "
                                   "and call load(path)");
    Config c;
    try {
      c = Config::parse(it->second);
    } catch (const invalid_argument& e) {  // file contents: a runtime_error, as in load(path)
      detail::raise<runtime_error>("Gmap::from_file", path.string(), ": bad gmap.config metadata (",
                                   e.what(), ")");
    }
    Gmap g(c);
    g.load(path);
    return g;
  }
  /// Every parameter and buffer as a TensorMap (PyTorch state_dict names).
  io::TensorMap state_dict(io::DType dtype = io::DType::F32) {
    return nn::state_dict(parameters(), dtype);
  }
  /// Writes the weights (dtype F32 or F16) with metadata gmap.format, gmap.config and `extra`,
  /// through a temporary file renamed on success (a failed write keeps the old file).
  /// @throws gmap::runtime_error if the file cannot be written
  void save(const std::filesystem::path& path, io::DType dtype = io::DType::F32,
            io::Metadata extra = {}) {
    extra["gmap.format"] = weights_format;
    extra["gmap.config"] = config_.to_string();
    io::write_safetensors(path, state_dict(dtype), extra);
  }

  /// Training mode for every module (BatchNorm batch statistics) or evaluation (the default).
  void train(bool on = true) {
    msfe_.train(on);
    pfe_.train(on);
  }

  /// The trunk (eq. 2–6): point features of Y from the tokens of X.
  /// @param[in] X  N × 3 normalized points (N ≥ the first scale's centres)
  /// @param[in] Y  N' × 3 normalized query points (e.g. X itself, or the whole cloud)
  /// @return F, N' × D (reference into the cache)
  template <class DX, class DY>
  const Matrix& features(const Eigen::MatrixBase<DX>& X, const Eigen::MatrixBase<DY>& Y,
                         Cache& cache, Eigen::Index fps_seed = 0) {
    msfe_.forward(X, cache.msfe, fps_seed);
    const std::size_t n = config_.scales.size();
    cache.centers.resize(n);
    cache.tokens.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      cache.centers[i] = &Msfe<Scalar, Backend>::centers(cache.msfe, i);
      cache.tokens[i] = &Msfe<Scalar, Backend>::tokens(cache.msfe, i);
    }
    return pfe_.forward(Y, cache.centers, cache.tokens, cache.pfe);
  }
  /// Backward of features(); ACCUMULATES the trunk's gradients.  @param[in] dF N' × D
  template <class DF>
  void features_backward(const Eigen::MatrixBase<DF>& dF, Cache& cache) {
    pfe_.backward(dF, cache.pfe, cache.dtokens);
    msfe_.backward(cache.dtokens, cache.msfe);
  }

  /// Seg-Net on the whole cloud, then the instances (see seg_net.hpp).
  /// @param[in] cloud #P × 3 points in any frame, finite, #P ≥ the first scale's centres (fewer
  ///   points than Config::points are re-used cyclically; more are sampled by FPS)
  /// @throws gmap::invalid_argument for too few points or non-finite coordinates
  SegmentationOutput<Scalar> segment(const PointCloud<Scalar>& cloud) {
    constexpr const char* fn = "Gmap::segment";
    const Eigen::Index need = std::max(config_.scales[0].centers, config_.scales[0].neighbors);
    if (cloud.rows() < need)
      detail::raise<invalid_argument>(fn, "the cloud has ", cloud.rows(),
                                      " points but this config needs at least ", need,
                                      " (its first scale's centres/neighbours); look closer or "
                                      "use a smaller config");
    if (!cloud.allFinite())
      detail::raise<invalid_argument>(fn,
                                      "the cloud has NaN or infinite coordinates; drop "
                                      "invalid depth pixels first");
    SegmentationOutput<Scalar> out;
    normalize(cloud, out.frame);
    const Matrix& Y = out.frame.points;
    const Eigen::Index np = Y.rows(), n = config_.points;
    if (np > n) {
      farthest_point_sampling(Y, n, 0, sample_, fps_);
    } else {
      sample_.resize(n);
      for (Eigen::Index i = 0; i < n; ++i) sample_(i) = i % np;
    }
    detail::ensure_shape(X_, n, 3);
    for (Eigen::Index i = 0; i < n; ++i) X_.row(i) = Y.row(sample_(i));
    const Matrix& F = features(X_, Y, infer_);
    const SegOutputs<Scalar> s = seg_.forward(F, infer_.seg);
    InstanceGroups g = group_instances(Y, *s.movable, *s.part, *s.offset, config_.cluster_radius,
                                       config_.min_instance_points);
    out.part_label = std::move(g.labels);
    out.part_class = std::move(g.classes);
    out.features = F;
    return out;
  }

  /// Para-Net for instances of a segmentation, mapped back to the cloud's frame.
  /// @param[in] seg     segment()'s output
  /// @param[in] kappas  instance labels (≥ 1) to estimate
  /// @return one joint per κ (type from the logit's sign, unit axis, origin, state clamped to
  ///         [0, 1], range in radians or metres)
  /// @throws gmap::invalid_argument for a κ with no points
  std::vector<Joint<Scalar>> estimate_joints(const SegmentationOutput<Scalar>& seg,
                                             std::span<const int> kappas) {
    const ParaOutputs<Scalar> o = para_.forward(seg.features, seg.part_label, kappas, infer_.para);
    std::vector<Joint<Scalar>> joints;
    for (std::size_t b = 0; b < kappas.size(); ++b) {
      const Eigen::Index r = Eigen::Index(b);
      Joint<Scalar> j;
      j.type = (*o.type_logit)(r, 0) > Scalar(0) ? JointType::prismatic : JointType::revolute;
      j.axis = o.direction->row(r).transpose();
      j.origin = seg.frame.to_input(o.position->row(r)).row(0).transpose();
      j.state = std::clamp((*o.state)(r, 0), Scalar(0), Scalar(1));
      const Scalar fraction = std::max((*o.range)(r, 0), Scalar(1e-3));
      j.range = j.type == JointType::revolute
                    ? fraction * Scalar(config_.max_revolute_range)
                    : fraction * Scalar(config_.max_prismatic_range) * seg.frame.scale;
      joints.push_back(j);
    }
    return joints;
  }

  /// Seg-Net and Para-Net for every instance: the front door of the learned perception.
  /// @param[in] cloud #P × 3 (see segment())
  /// @return #P labels and one part per instance (semantic "door" for a revolute-part class,
  ///         "drawer" for a prismatic-part class)
  Perception<Scalar> perceive(const PointCloud<Scalar>& cloud) {
    SegmentationOutput<Scalar> s = segment(cloud);
    Perception<Scalar> p;
    p.part_label = s.part_label;
    std::vector<int> kappas;
    for (std::size_t k = 0; k < s.part_class.size(); ++k) kappas.push_back(int(k) + 1);
    if (kappas.empty()) return p;
    const auto joints = estimate_joints(s, kappas);
    for (std::size_t k = 0; k < joints.size(); ++k)
      p.parts.push_back({s.part_class[k] == 2 ? "drawer" : "door", joints[k]});
    return p;
  }

  void zero_grad() {
    msfe_.zero_grad();
    pfe_.zero_grad();
    seg_.zero_grad();
    para_.zero_grad();
    afford_.zero_grad();
  }
  /// Every parameter and buffer, msfe.* then pfe.*, seg.*, para.*, afford.*.
  std::vector<nn::Parameter<Scalar>> parameters() {
    auto p = msfe_.parameters();
    detail::append(p, pfe_.parameters());
    detail::append(p, seg_.parameters());
    detail::append(p, para_.parameters());
    detail::append(p, afford_.parameters());
    return p;
  }

  const Config& config() const { return config_; }
  Msfe<Scalar, Backend>& msfe() { return msfe_; }
  Pfe<Scalar, Backend>& pfe() { return pfe_; }
  SegNet<Scalar, Backend>& seg() { return seg_; }
  ParaNet<Scalar, Backend>& para() { return para_; }
  AffordNet<Scalar, Backend>& afford() { return afford_; }
  /// The cache of the last segment()/perceive() (features, patches, Seg-Net outputs).
  Cache& inference_cache() { return infer_; }

 private:
  Config config_;
  Msfe<Scalar, Backend> msfe_;
  Pfe<Scalar, Backend> pfe_;
  SegNet<Scalar, Backend> seg_;
  ParaNet<Scalar, Backend> para_;
  AffordNet<Scalar, Backend> afford_;
  Cache infer_;
  Matrix X_;
  IndexVector sample_;
  FpsWorkspace<Scalar> fps_;
};

}  // namespace gmap::model
