/// @file
/// gmap::model::Config: every size of the GMAP networks (MSFE eq. 2–4, PFE eq. 5–6, Seg-Net
/// eq. 7, Para-Net eq. 9–10, Afford-Net eq. 14–16) in one printable value that a weights file
/// stores in its `__metadata__`, so a file says what it is.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"

namespace gmap::model {

/// One scale of the multi-scale patching and encoding (eq. 2–4).
struct ScaleConfig {
  Eigen::Index centers = 0;    ///< mᵢ, patch centres (FPS of the previous scale's points)
  Eigen::Index neighbors = 0;  ///< kᵢ, neighbours per patch (KNN in the previous scale)
  Eigen::Index dim = 0;        ///< dᵢ, token width of the scale's ViT encoder
  bool operator==(const ScaleConfig&) const = default;
};

/// The sizes of a GMAP network. `base()` is the paper's (and its public reproduction's);
/// `tiny()` is small enough to train on a 2-core CPU (see docs/model.md for the measurements).
struct Config {
  /// N, points the MSFE samples from the cloud (FPS); the PFE labels every input point (N').
  Eigen::Index points = 8192;
  /// Scales, first to last: scale 1 patches the N points, scale i > 1 the centres of scale i−1.
  std::vector<ScaleConfig> scales = {{512, 32, 384}, {256, 8, 384}, {64, 8, 384}};
  Eigen::Index depth = 6;  ///< transformer blocks per scale encoder
  Eigen::Index heads = 6;  ///< attention heads (divides every dᵢ)
  double mlp_ratio = 4.0;  ///< hidden width of the blocks' MLP over dᵢ
  Eigen::Index pointnet_a = 128, pointnet_b = 256, pointnet_c = 512;  ///< MiniPointNet widths
  Eigen::Index pos_hidden = 128;  ///< hidden width of θ_enc, the centre-position MLP
  /// Eq. 4's token merge (scale i pools θ_merge of the previous scale's tokens). false: every
  /// scale encodes its own patches of the N points with its own MiniPointNet (the public
  /// PyTorch reproduction's independent scales), for comparison.
  bool token_merge = true;
  /// BatchNorm statistics over the points of each cloud, in training and in inference
  /// (nn::NormStatistics::batch). GMAP runs one cloud per forward, and a cloud's global pool
  /// (eq. 6) is constant over its points, so the batch statistics of one cloud differ from
  /// running averages over many: normalising each cloud by its own statistics makes inference
  /// compute what training computed. false: PyTorch's eval() with running averages.
  bool cloud_norm = true;
  std::vector<Eigen::Index> pfe_dims = {512, 256};  ///< θ_conv widths; the last is D (eq. 6)
  Eigen::Index head_hidden = 256;                   ///< hidden width of every prediction head
  Eigen::Index part_classes = 3;  ///< γ classes: 0 static, 1 revolute part, 2 prismatic part
  Eigen::Index noise_dim = 16;    ///< z of Afford-Net's proposal head (eq. 14)
  Eigen::Index proposals = 100;   ///< N of Min-of-N (eq. 15)
  double cluster_radius = 0.06;   ///< instance grouping radius in the normalized frame
  Eigen::Index min_instance_points = 16;  ///< smaller groups of movable points are dropped
  double max_revolute_range = 3.14159265358979323846;  ///< range head's revolute scale (rad)
  double max_prismatic_range = 1.0;  ///< range head's prismatic scale (normalized units)

  bool operator==(const Config&) const = default;

  /// The paper's GMAP-B: 8192 points, scales {512, 256, 64} × K {32, 8, 8}, width 384, depth 6,
  /// 6 heads (Point-MAE/Point-MGE's ViT-S encoder at every scale).
  static Config base() { return Config{}; }

  /// GMAP-Tiny: 2048 points, scales {128, 64, 16} × K {32, 8, 8}, width 128, depth 4, 4 heads,
  /// D = 128: about 1.4 GFLOP per forward, 45× fewer than base(). Chosen by measurement on the
  /// 2-core AVX2 machine the project trains on (docs/model.md): a width-192 variant with a
  /// 256-wide PFE cost 0.47 s per training sample; this one trains at ~3× the rate.
  static Config tiny() {
    Config c;
    c.points = 2048;
    c.scales = {{128, 32, 128}, {64, 8, 128}, {16, 8, 128}};
    c.depth = 4;
    c.heads = 4;
    c.pointnet_a = 32;
    c.pointnet_b = 64;
    c.pointnet_c = 128;
    c.pos_hidden = 64;
    c.pfe_dims = {128, 128};
    c.head_hidden = 128;
    return c;
  }

  /// D, the width of the point features F (eq. 6).
  Eigen::Index feature_dim() const { return pfe_dims.empty() ? 0 : pfe_dims.back(); }
  /// Σᵢ dᵢ, the width of the propagated features f (eq. 5).
  Eigen::Index propagated_dim() const {
    Eigen::Index s = 0;
    for (const auto& sc : scales) s += sc.dim;
    return s;
  }

  /// Checks every size.
  /// @param[in] fn  the caller's name for the message
  /// @throws gmap::invalid_argument naming the first bad size and how to fix it
  void validate(const char* fn = "Config::validate") const {
    if (scales.empty()) detail::raise<invalid_argument>(fn, "no scales; use Config::tiny()");
    Eigen::Index prev = points;
    for (std::size_t i = 0; i < scales.size(); ++i) {
      const auto& s = scales[i];
      if (s.centers < 1 || s.centers > prev || s.neighbors < 1 || s.neighbors > prev || s.dim < 1)
        detail::raise<invalid_argument>(
            fn, "scale ", i, " (", s.centers, " centres, ", s.neighbors, " neighbours, width ",
            s.dim, ") needs 1 ≤ m, k ≤ the previous scale's ", prev, " points and a width ≥ 1");
      // heads < 1 is refused below as out of range (and would divide by zero here).
      if (heads >= 1 && s.dim % heads != 0)
        detail::raise<invalid_argument>(fn, "scale ", i, " width ", s.dim,
                                        " is not a multiple of heads = ", heads);
      prev = s.centers;
    }
    if (depth < 1 || heads < 1 || !(mlp_ratio > 0) || pointnet_a < 1 || pointnet_b < 1 ||
        pointnet_c < 1 || pos_hidden < 1 || pfe_dims.empty() || head_hidden < 1 ||
        part_classes < 2 || noise_dim < 0 || proposals < 1 || !(cluster_radius > 0) ||
        min_instance_points < 1 || !(max_revolute_range > 0) || !(max_prismatic_range > 0))
      detail::raise<invalid_argument>(fn, "a size is out of range in ", to_string(),
                                      "; start from Config::tiny() or Config::base()");
    for (auto d : pfe_dims)
      if (d < 1) detail::raise<invalid_argument>(fn, "pfe_dims must be ≥ 1");
  }

  /// One line `key=value;...` (what weights files store under `__metadata__["gmap.config"]`).
  std::string to_string() const {
    std::ostringstream o;
    o.precision(17);
    o << "points=" << points << ";scales=";
    for (std::size_t i = 0; i < scales.size(); ++i)
      o << (i ? "," : "") << scales[i].centers << 'x' << scales[i].neighbors << 'x'
        << scales[i].dim;
    o << ";depth=" << depth << ";heads=" << heads << ";mlp_ratio=" << mlp_ratio
      << ";pointnet=" << pointnet_a << 'x' << pointnet_b << 'x' << pointnet_c
      << ";pos_hidden=" << pos_hidden << ";token_merge=" << (token_merge ? 1 : 0)
      << ";cloud_norm=" << (cloud_norm ? 1 : 0) << ";pfe=";
    for (std::size_t i = 0; i < pfe_dims.size(); ++i) o << (i ? "," : "") << pfe_dims[i];
    o << ";head_hidden=" << head_hidden << ";part_classes=" << part_classes
      << ";noise_dim=" << noise_dim << ";proposals=" << proposals
      << ";cluster_radius=" << cluster_radius << ";min_instance_points=" << min_instance_points
      << ";max_revolute_range=" << max_revolute_range
      << ";max_prismatic_range=" << max_prismatic_range;
    return o.str();
  }

  /// Parses to_string()'s form; keys not given keep base()'s values.
  /// @throws gmap::invalid_argument for an unknown key or a malformed value
  static Config parse(const std::string& text) {
    constexpr const char* fn = "Config::parse";
    Config c;
    std::istringstream in(text);
    std::string item;
    auto ints = [&](const std::string& v, char sep) {
      std::vector<Eigen::Index> r;
      std::istringstream s(v);
      std::string t;
      while (std::getline(s, t, sep)) {
        std::size_t used = 0;
        long long x = 0;
        try {
          x = std::stoll(t, &used);
        } catch (...) {
          used = std::string::npos;
        }
        if (used != t.size() || t.empty())
          detail::raise<invalid_argument>(fn, "'", v, "' is not a list of integers");
        r.push_back(Eigen::Index(x));
      }
      return r;
    };
    auto one = [&](const std::string& v) {
      auto r = ints(v, ',');
      if (r.size() != 1) detail::raise<invalid_argument>(fn, "'", v, "' is not one integer");
      return r[0];
    };
    auto real = [&](const std::string& v) {
      std::size_t used = 0;
      double x = 0;
      try {
        x = std::stod(v, &used);
      } catch (...) {
        used = std::string::npos;
      }
      if (used != v.size()) detail::raise<invalid_argument>(fn, "'", v, "' is not a number");
      return x;
    };
    while (std::getline(in, item, ';')) {
      if (item.empty()) continue;
      const auto eq = item.find('=');
      if (eq == std::string::npos)
        detail::raise<invalid_argument>(fn, "'", item, "' is not key=value");
      const std::string k = item.substr(0, eq), v = item.substr(eq + 1);
      if (k == "points") {
        c.points = one(v);
      } else if (k == "scales") {
        c.scales.clear();
        std::istringstream s(v);
        std::string t;
        while (std::getline(s, t, ',')) {
          auto m = ints(t, 'x');
          if (m.size() != 3)
            detail::raise<invalid_argument>(fn, "scale '", t,
                                            "' is not centres x neighbours x dim");
          c.scales.push_back({m[0], m[1], m[2]});
        }
      } else if (k == "depth") {
        c.depth = one(v);
      } else if (k == "heads") {
        c.heads = one(v);
      } else if (k == "mlp_ratio") {
        c.mlp_ratio = real(v);
      } else if (k == "pointnet") {
        auto m = ints(v, 'x');
        if (m.size() != 3) detail::raise<invalid_argument>(fn, "pointnet needs a x b x c");
        c.pointnet_a = m[0], c.pointnet_b = m[1], c.pointnet_c = m[2];
      } else if (k == "pos_hidden") {
        c.pos_hidden = one(v);
      } else if (k == "token_merge") {
        c.token_merge = one(v) != 0;
      } else if (k == "cloud_norm") {
        c.cloud_norm = one(v) != 0;
      } else if (k == "pfe") {
        c.pfe_dims = ints(v, ',');
      } else if (k == "head_hidden") {
        c.head_hidden = one(v);
      } else if (k == "part_classes") {
        c.part_classes = one(v);
      } else if (k == "noise_dim") {
        c.noise_dim = one(v);
      } else if (k == "proposals") {
        c.proposals = one(v);
      } else if (k == "cluster_radius") {
        c.cluster_radius = real(v);
      } else if (k == "min_instance_points") {
        c.min_instance_points = one(v);
      } else if (k == "max_revolute_range") {
        c.max_revolute_range = real(v);
      } else if (k == "max_prismatic_range") {
        c.max_prismatic_range = real(v);
      } else {
        detail::raise<invalid_argument>(fn, "unknown key '", k, "' in '", text, "'");
      }
    }
    c.validate(fn);
    return c;
  }
};

}  // namespace gmap::model
