// The whole GMAP forward (MSFE eq. 2–4, PFE eq. 5–6, Seg-Net eq. 7, Para-Net eq. 9–10,
// Afford-Net eq. 14, 16) written with libtorch ops, from a gmap::model::Config and a state_dict
// (gmap's Gmap::state_dict() or the TensorMap of a Gmap::save file). A test and benchmark oracle
// only (Debian's libtorch-dev): nothing under include/ depends on it.
//
// Only the networks are re-implemented. The patches (FPS centres, KNN neighbours) and the
// propagation's 3 nearest centres come from gmap (Geometry, filled from a Gmap::Cache or from
// gmap's geometry functions), so a comparison isolates the networks. The propagation weights
// are recomputed here from the positions (inverse squared distances with PointNet++'s ε = 1e-8
// and gmap's exact-hit rule), which checks that rule too.
//
// Layouts follow gmap: row-major (rows × channels), kernel-size-1 convolutions as Linear over
// rows, BatchNorm1d statistics over all rows of the batch.
#pragma once

#include <torch/torch.h>
// torch first: its headers define macros that must not see Eigen's.

#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "gmap/io/tensor.hpp"
#include "gmap/model/config.hpp"

namespace gmap::test_torch {

/// The non-differentiated geometry of one forward (int64 indices, positions in `dtype`).
struct Geometry {
  torch::Tensor X;                     ///< N × 3, the MSFE's points
  torch::Tensor Y;                     ///< N' × 3, the PFE's query points
  std::vector<torch::Tensor> centers;  ///< Cᵢ, mᵢ × 3
  std::vector<torch::Tensor> neighbors;  ///< mᵢ × kᵢ: into X (scale 0 or independent), else Cᵢ₋₁
  std::vector<torch::Tensor> prop_indices;  ///< N' × K nearest centres of Cᵢ, nearest first
};

/// An Eigen/gmap matrix (any scalar) as a contiguous torch tensor of `dtype` (a copy).
template <class Derived>
torch::Tensor to_torch(const Eigen::MatrixBase<Derived>& m, torch::Dtype dtype) {
  using Scalar = typename Derived::Scalar;
  const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  torch::Dtype src;
  if constexpr (std::is_same_v<Scalar, float>)
    src = torch::kFloat32;
  else if constexpr (std::is_same_v<Scalar, double>)
    src = torch::kFloat64;
  else
    src = torch::kInt64;
  static_assert(sizeof(Scalar) == 8 || std::is_same_v<Scalar, float>, "unsupported scalar");
  return torch::from_blob(const_cast<Scalar*>(r.data()), {r.rows(), r.cols()},
                          torch::TensorOptions().dtype(src))
      .to(dtype, /*non_blocking=*/false, /*copy=*/true);
}

/// Geometry of the last Gmap::features(X, Y, cache) call, from its cache.
template <class Cache, class DX, class DY>
Geometry geometry_from(const model::Config& c, const Cache& cache, const Eigen::MatrixBase<DX>& X,
                       const Eigen::MatrixBase<DY>& Y, torch::Dtype dtype) {
  Geometry g;
  g.X = to_torch(X, dtype);
  g.Y = to_torch(Y, dtype);
  for (std::size_t i = 0; i < c.scales.size(); ++i) {
    const auto& L = cache.msfe.patches.scales[i];
    g.centers.push_back(to_torch(L.centers, dtype));
    const bool own = i > 0 && !c.token_merge;  // independent scale: its own KNN in X
    g.neighbors.push_back(
        to_torch(own ? cache.msfe.scales[i].neighbors : L.neighbors, torch::kInt64));
    g.prop_indices.push_back(to_torch(cache.pfe.props[i].indices, torch::kInt64));
  }
  return g;
}

/// PointNet++ weights w_qk = (1/(d²_qk + ε)) / Σ_j 1/(d²_qj + ε), ε = 1e-8, and gmap's exact-hit
/// rule: a query at distance 0 from its nearest centre takes that centre only.
/// @param Y N' × 3, C m × 3, idx N' × K (int64)  @return N' × K
inline torch::Tensor propagation_weights(const torch::Tensor& Y, const torch::Tensor& C,
                                         const torch::Tensor& idx) {
  const int64_t n = idx.size(0), k = idx.size(1);
  auto d = C.index_select(0, idx.reshape({-1})).reshape({n, k, 3}) - Y.unsqueeze(1);
  auto d2 = (d * d).sum(-1);
  auto w = 1.0 / (d2 + 1e-8);
  w = w / w.sum(1, true);
  auto hit = (d2.select(1, 0) == 0).unsqueeze(1);
  auto one_hot = torch::zeros_like(w);
  one_hot.select(1, 0).fill_(1.0);
  return torch::where(hit, one_hot, w);
}

/// GMAP in libtorch. Parameters (requires_grad when `grad`) and BatchNorm buffers by gmap name.
class TorchGmap {
 public:
  TorchGmap(const model::Config& c, const io::TensorMap& state, torch::Dtype dtype, bool grad)
      : c_(c), dtype_(dtype) {
    for (const auto& [name, t] : state) {
      std::vector<int64_t> shape(t.shape.begin(), t.shape.end());
      if (shape.size() == 3 && shape[2] == 1) shape.pop_back();  // Conv1d (out, in, 1)
      torch::Tensor v =
          torch::from_blob(const_cast<double*>(t.values.data()), {int64_t(t.values.size())},
                           torch::TensorOptions().dtype(torch::kFloat64))
              .reshape(shape)
              .to(dtype, false, true);
      const bool buffer = ends_with(name, "running_mean") || ends_with(name, "running_var") ||
                          ends_with(name, "num_batches_tracked");
      if (buffer) {
        if (ends_with(name, "num_batches_tracked")) v = v.to(torch::kInt64);
        buffers[name] = v;
      } else {
        params[name] = grad ? v.requires_grad_(true) : v;
      }
    }
    // Float clamps as gmap's L2Normalize / Rotation6d: √ε_mach of the scalar (tol::eps_12).
    norm_eps_ = dtype == torch::kFloat32 ? std::sqrt(double(std::numeric_limits<float>::epsilon()))
                                         : std::sqrt(std::numeric_limits<double>::epsilon());
  }

  /// BatchNorm batch statistics (and running-statistic updates) or evaluation: running
  /// statistics, or the batch's without updates when Config::cloud_norm.
  void train(bool on) { training_ = on; }
  /// Factored form of the two concatenation convs, as gmap computes them (same function):
  /// MiniPointNet's conv(2b→c) of [g repeated | f] as (g·W_gᵀ + b) repeated + f·W_fᵀ, and
  /// PFE's first conv of [pool broadcast | ⊕ᵢ 𝒫ᵢ(T̂ᵢ)] as (pool·W_gᵀ + b) + Σᵢ 𝒫ᵢ(T̂ᵢ·W_fᵢᵀ).
  /// Off by default (the literal form of Point-MAE's public code): the benchmark runs both, so
  /// gmap is compared with the stronger libtorch too, and the parity test checks the algebra.
  void factored(bool on) { factored_ = on; }

  /// T̂ᵢ for every scale (eq. 2–4).
  std::vector<torch::Tensor> msfe(const Geometry& g) {
    std::vector<torch::Tensor> out;
    const std::size_t n = c_.scales.size();
    for (std::size_t i = 0; i < n; ++i) {
      const std::string s = std::to_string(i);
      const int64_t m = g.centers[i].size(0), k = g.neighbors[i].size(1);
      const torch::Tensor& C = g.centers[i];
      torch::Tensor T;
      if (i == 0 || !c_.token_merge) {
        // eq. 3: MiniPointNet(P − C) (Point-MAE's Encoder), rows j·k + t
        auto rel =
            (g.X.index_select(0, g.neighbors[i].reshape({-1})).reshape({m, k, 3}) - C.unsqueeze(1))
                .reshape({m * k, 3});
        T = mini_pointnet("msfe.patch_embeds." + std::to_string(c_.token_merge ? 0 : i) + ".", rel,
                          m, k);
      } else {
        // eq. 4: max over kᵢ of θ_merge(T̂ᵢ₋₁[Pᵢ])
        auto gathered = out[i - 1].index_select(0, g.neighbors[i].reshape({-1}));
        auto merged = lin("msfe.merges." + s + ".", gathered);
        T = std::get<0>(merged.reshape({m, k, merged.size(1)}).max(1));
      }
      T = T + mlp("msfe.pos_embeds." + s + ".", C);  // + θ_enc(Cᵢ)
      out.push_back(encoder("msfe.encoders." + s + ".", T));
    }
    return out;
  }

  /// F, N' × D (eq. 5–6) from the tokens.
  torch::Tensor pfe(const Geometry& g, const std::vector<torch::Tensor>& tokens) {
    std::vector<torch::Tensor> fs, ws;
    for (std::size_t i = 0; i < tokens.size(); ++i) {
      const auto& idx = g.prop_indices[i];
      const int64_t n = idx.size(0), k = idx.size(1);
      ws.push_back(propagation_weights(g.Y, g.centers[i], idx));
      auto gathered = tokens[i].index_select(0, idx.reshape({-1})).reshape({n, k, -1});
      fs.push_back((gathered * ws.back().unsqueeze(2)).sum(1));  // eq. 5
    }
    auto f = torch::cat(fs, 1);
    auto gl = std::get<0>(f.max(0, true)) + f.mean(0, true);  // eq. 6: M(f) + A(f)
    torch::Tensor x;
    if (factored_) {  // (gl·W_gᵀ + b) + Σᵢ 𝒫ᵢ(T̂ᵢ·W_fᵢᵀ)
      const auto& W = p("pfe.convs.0.0.weight");
      const int64_t sd = f.size(1);
      x = lin_part("pfe.convs.0.0.", gl, 0, sd, true);
      int64_t off = sd;
      for (std::size_t i = 0; i < tokens.size(); ++i) {
        const auto& idx = g.prop_indices[i];
        const int64_t d = tokens[i].size(1);
        auto u = torch::matmul(tokens[i], W.narrow(1, off, d).t());
        x = x + (u.index_select(0, idx.reshape({-1})).reshape({idx.size(0), idx.size(1), -1}) *
                 ws[i].unsqueeze(2))
                    .sum(1);
        off += d;
      }
    } else {
      x = lin("pfe.convs.0.0.", torch::cat({gl.expand({f.size(0), -1}), f}, 1));
    }
    x = torch::relu(bn("pfe.convs.0.1.", x));
    for (std::size_t j = 1; j < c_.pfe_dims.size(); ++j) {
      const std::string p = "pfe.convs." + std::to_string(j) + ".";
      x = torch::relu(bn(p + "1.", lin(p + "0.", x)));
    }
    return x;
  }

  torch::Tensor features(const Geometry& g) { return pfe(g, msfe(g)); }

  struct Seg {
    torch::Tensor movable, part, offset;
  };
  Seg seg(const torch::Tensor& F) {  // eq. 7 and the instance offset
    return {mlp("seg.movable.", F), mlp("seg.part.", F), mlp("seg.offset.", F)};
  }

  struct Para {
    torch::Tensor type_logit, direction, position, state, range;
  };
  /// Eq. 9–10 for the parts `kappas` of the per-point `labels`.
  Para para(const torch::Tensor& F, const std::vector<int>& labels,
            const std::vector<int>& kappas) {
    auto lab = torch::tensor(std::vector<int64_t>(labels.begin(), labels.end()));
    std::vector<torch::Tensor> rows;
    for (int kappa : kappas) {
      auto in = (lab == kappa).to(F.dtype()).unsqueeze(1), out = 1.0 - in;
      // An empty side is a zero half (gmap::nn::SegmentMean).
      auto a = (F * in).sum(0, true) / in.sum().clamp_min(1.0);
      auto b = (F * out).sum(0, true) / out.sum().clamp_min(1.0);
      rows.push_back(torch::cat({a, b}, 1));
    }
    auto Fk = torch::cat(rows, 0);
    Para o;
    o.type_logit = mlp("para.type.", Fk);
    o.direction = torch::nn::functional::normalize(
        mlp("para.orientation.", Fk),
        torch::nn::functional::NormalizeFuncOptions().p(2).dim(1).eps(norm_eps_));
    o.position = mlp("para.position.", Fk);
    o.state = torch::sigmoid(mlp("para.state.", Fk));
    o.range = torch::sigmoid(mlp("para.range.", Fk));
    return o;
  }

  /// Eq. 14: (B·n) × 9 row-major rotations from B × D features, (B·n) × noise z, B actions.
  torch::Tensor propose(const torch::Tensor& Fp, const torch::Tensor& z,
                        const std::vector<int>& action) {
    const int64_t b = Fp.size(0), n = z.size(0) / b;
    auto a = action_column(action).repeat_interleave(n, 0);
    auto in = torch::cat({Fp.repeat_interleave(n, 0), z, a}, 1);
    return rotation_6d(mlp("afford.proposal.", in));
  }
  /// Eq. 16: B × 1 logits from B × D features, B × 9 rotations and B actions.
  torch::Tensor score(const torch::Tensor& Fp, const torch::Tensor& R,
                      const std::vector<int>& action) {
    return mlp("afford.score.", torch::cat({Fp, R, action_column(action)}, 1));
  }

  /// Gram–Schmidt 6D → SO(3) (Zhou et al. 2019), columns b1 b2 b3, row-major 3×3 per row.
  torch::Tensor rotation_6d(const torch::Tensor& x) const {
    auto a1 = x.slice(1, 0, 3), a2 = x.slice(1, 3, 6);
    auto b1 = a1 / a1.norm(2, 1, true).clamp_min(norm_eps_);
    auto u = a2 - (b1 * a2).sum(1, true) * b1;
    auto b2 = u / u.norm(2, 1, true).clamp_min(norm_eps_);
    auto b3 = torch::cross(b1, b2, 1);
    return torch::stack({b1, b2, b3}, 2).reshape({x.size(0), 9});
  }

  std::map<std::string, torch::Tensor> params, buffers;

 private:
  static bool ends_with(const std::string& s, const std::string& e) {
    return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
  }
  const torch::Tensor& p(const std::string& name) const {
    auto it = params.find(name);
    if (it == params.end()) throw std::runtime_error("TorchGmap: no parameter " + name);
    return it->second;
  }
  torch::Tensor action_column(const std::vector<int>& action) const {
    std::vector<double> a(action.begin(), action.end());
    return torch::tensor(a, torch::TensorOptions().dtype(torch::kFloat64)).to(dtype_).unsqueeze(1);
  }
  torch::Tensor lin(const std::string& pre, const torch::Tensor& x) const {
    auto b = params.find(pre + "bias");
    return torch::linear(x, p(pre + "weight"), b == params.end() ? torch::Tensor() : b->second);
  }
  /// x·W[:, from : from + width]ᵀ (+ b): a Linear restricted to some of its input columns.
  torch::Tensor lin_part(const std::string& pre, const torch::Tensor& x, int64_t from,
                         int64_t width, bool bias) const {
    auto b = params.find(pre + "bias");
    return torch::linear(x, p(pre + "weight").narrow(1, from, width),
                         bias && b != params.end() ? b->second : torch::Tensor());
  }
  torch::Tensor bn(const std::string& pre, const torch::Tensor& x) {
    auto& rm = buffers.at(pre + "running_mean");
    auto& rv = buffers.at(pre + "running_var");
    if (training_) {
      auto nb = buffers.find(pre + "num_batches_tracked");
      if (nb != buffers.end()) nb->second += 1;
    }
    // PyTorch's defaults, as gmap::nn::BatchNorm1d: momentum 0.1, eps 1e-5. Evaluation with
    // Config::cloud_norm normalises by the cloud's own statistics without updating the running
    // ones (gmap::nn::NormStatistics::batch): batch_norm in training form without buffers.
    if (!training_ && c_.cloud_norm)
      return torch::batch_norm(x, p(pre + "weight"), p(pre + "bias"), {}, {}, true, 0.1, 1e-5,
                               false);
    return torch::batch_norm(x, p(pre + "weight"), p(pre + "bias"), rm, rv, training_, 0.1, 1e-5,
                             false);
  }
  torch::Tensor ln(const std::string& pre, const torch::Tensor& x) const {
    // eps 1e-5: gmap's LayerNorm/TransformerBlock/TransformerEncoder default, which Msfe uses
    // (nn.LayerNorm's default, as Point-MAE).
    return torch::layer_norm(x, {x.size(1)}, p(pre + "weight"), p(pre + "bias"), 1e-5);
  }
  /// Linear, GELU (erf), Linear: fc1 / fc2.
  torch::Tensor mlp(const std::string& pre, const torch::Tensor& x) const {
    return lin(pre + "fc2.", torch::gelu(lin(pre + "fc1.", x)));
  }
  /// Point-MAE's Encoder on (m·k) × 3 rows: conv-BN-ReLU-conv, max over k, [global | local],
  /// conv-BN-ReLU-conv, max over k → m × C.
  torch::Tensor mini_pointnet(const std::string& pre, const torch::Tensor& x, int64_t m,
                              int64_t k) {
    auto f = lin(pre + "first_conv.3.",
                 torch::relu(bn(pre + "first_conv.1.", lin(pre + "first_conv.0.", x))));
    const int64_t b = f.size(1);
    auto f3 = f.reshape({m, k, b});
    auto fg = std::get<0>(f3.max(1, true));
    torch::Tensor z1;
    if (factored_) {  // (g·W_gᵀ + b) repeated + f·W_fᵀ
      auto gw = lin_part(pre + "second_conv.0.", fg.reshape({m, b}), 0, b, true);
      auto fw = lin_part(pre + "second_conv.0.", f, b, b, false);
      z1 = (fw.reshape({m, k, -1}) + gw.unsqueeze(1)).reshape({m * k, -1});
    } else {
      auto h = torch::cat({fg.expand({m, k, b}), f3}, 2).reshape({m * k, 2 * b});
      z1 = lin(pre + "second_conv.0.", h);
    }
    auto z = lin(pre + "second_conv.3.", torch::relu(bn(pre + "second_conv.1.", z1)));
    return std::get<0>(z.reshape({m, k, z.size(1)}).max(1));
  }
  /// timm's Attention (qkv bias), one sequence of T tokens.
  torch::Tensor attention(const std::string& pre, const torch::Tensor& x) const {
    const int64_t t = x.size(0), ch = x.size(1), h = c_.heads, d = ch / h;
    auto qkv = lin(pre + "qkv.", x).reshape({t, 3, h, d}).permute({1, 2, 0, 3});
    auto q = qkv[0], k = qkv[1], v = qkv[2];
    auto a =
        torch::softmax(torch::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(double(d))), -1);
    return lin(pre + "proj.", torch::matmul(a, v).transpose(0, 1).reshape({t, ch}));
  }
  /// Pre-norm ViT blocks and the final LayerNorm.
  torch::Tensor encoder(const std::string& pre, torch::Tensor x) const {
    for (Eigen::Index j = 0; j < c_.depth; ++j) {
      const std::string b = pre + "blocks." + std::to_string(j) + ".";
      x = x + attention(b + "attn.", ln(b + "norm1.", x));
      x = x + mlp(b + "mlp.", ln(b + "norm2.", x));
    }
    return ln(pre + "norm.", x);
  }

  model::Config c_;
  torch::Dtype dtype_;
  double norm_eps_ = 0;
  bool training_ = false;
  bool factored_ = false;
};

}  // namespace gmap::test_torch
