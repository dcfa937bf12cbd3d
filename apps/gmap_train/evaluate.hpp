/// @file
/// gmap-train eval: the paper's Table 1 metrics of a weights file on a dataset split, written as
/// Markdown and CSV (atomically). Segmentation: per sample, the mean over the true labels
/// (static and every visible part) of the IoU with the predicted instance matched to it
/// (greedy by IoU, one prediction per true label), averaged over samples. Joint parameters:
/// Para-Net on the true part masks (the paper's Para-Net is conditioned on the selected part),
/// revolute orientation (°), position (axis-point to true axis line, normalized cloud units),
/// state (|Δs|·L in °), prismatic orientation (°) and state (|Δs|, normalized), type accuracy.
/// Afford-Net: on 16 contacts of one part per sample labelled by gmap's own collision-checked
/// plans (afford_labels.hpp), the accuracy of σ(a_s) > ½, the plan success of the best-scored
/// contact (top-1) and the contacts' success rate (what a random pick gets).
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "afford_labels.hpp"
#include "data_loader.hpp"
#include "gmap/metrics/instance_iou.hpp"
#include "gmap/metrics/joint_errors.hpp"
#include "gmap/model/gmap.hpp"

namespace gmap_train {

struct EvalOptions {
  std::filesystem::path weights;
  std::vector<std::string> data;
  std::string split = "test";
  std::filesystem::path out;
  std::string title = "GMAP evaluation";
  std::string categories;  ///< comma separated; empty: all
};

/// Running means of one table.
struct EvalTable {
  double miou = 0, rev_ori = 0, rev_pos = 0, rev_state = 0, pri_ori = 0, pri_state = 0, type = 0;
  /// Afford-Net against gmap's own plan labels (afford_labels.hpp): accuracy of σ(a_s) > ½ over
  /// every query, success of the best-scored query per sample, and the queries' success rate.
  double afford_acc = 0, afford_top1 = 0, afford_base = 0;
  long samples = 0, revolute = 0, prismatic = 0, joints = 0, afford_queries = 0, afford_sets = 0;
};

/// Evaluates one weights file; returns the table (also written to out.md and out.csv).
inline EvalTable evaluate(const EvalOptions& o) {
  auto net = gmap::model::Gmap<float>::from_file(o.weights);
  net.train(false);
  const auto& cfg = net.config();
  const auto samples = list_samples(o.data, o.split);
  EvalTable t;
  std::map<std::string, EvalTable> per_category;
  Augment none;
  none.enabled = false;
  typename gmap::model::AffordNet<float>::ScoreCache score_cache;
  std::set<std::string> seen;  // the categories of the data, for the --categories message
  for (const auto& path : samples) {
    gmap::io::SampleRecord r;
    try {
      r = gmap::io::read_sample(path);
    } catch (const std::exception& e) {
      gmap::detail::raise<gmap::runtime_error>("gmap-train eval", "cannot read the sample ",
                                               path.string(), " (", e.what(),
                                               "); regenerate it or drop it from the split file");
    }
    seen.insert(r.category);
    if (!o.categories.empty() &&
        ("," + o.categories + ",").find("," + r.category + ",") == std::string::npos)
      continue;
    std::mt19937_64 rng(0);
    const Example ex =
        make_example(r, std::max<Eigen::Index>(cfg.points, r.points.rows()), cfg, none, rng);
    const gmap::PointCloud<float> cloud = ex.frame.to_input(ex.Y);
    const auto seg = net.segment(cloud);
    EvalTable* tabs[2] = {&t, &per_category[r.category]};
    const double miou = gmap::metrics::instance_miou(seg.part_label, ex.labels).miou;
    // Afford-Net: labelled queries on one part (seeded by the sample's position in the split).
    double acc = 0, top1 = 0, base = 0;
    std::vector<AffordQuery> queries;
    {
      std::mt19937_64 qrng(Loader::gmap_seed(0, std::uint64_t(&path - samples.data()), 5));
      queries = afford_queries(ex, AffordSampling{}, qrng);
    }
    if (!queries.empty()) {
      const Eigen::Index m = Eigen::Index(queries.size());
      Mf Fq(m, cfg.feature_dim());
      for (Eigen::Index i = 0; i < m; ++i)
        Fq.row(i) = seg.features.row(queries[std::size_t(i)].point);
      const Mf R9 = query_rotations(queries);
      const std::vector<int> a = query_actions(queries);
      const Mf logit = net.afford().score(Fq, R9, a, score_cache);
      Eigen::Index best = 0;
      for (Eigen::Index i = 0; i < m; ++i) {
        const bool ok = queries[std::size_t(i)].success > 0.5f;
        acc += (logit(i, 0) > 0) == ok;
        base += ok;
        if (logit(i, 0) > logit(best, 0)) best = i;
      }
      top1 = queries[std::size_t(best)].success;
    }
    std::vector<gmap::Joint<float>> joints;
    if (!ex.kappas.empty()) {
      gmap::model::SegmentationOutput<float> truth = seg;
      truth.part_label = ex.labels;
      joints = net.estimate_joints(truth, ex.kappas);
    }
    for (EvalTable* tab : tabs) {
      tab->miou += miou;
      ++tab->samples;
      if (!queries.empty()) {
        tab->afford_acc += acc, tab->afford_base += base;
        tab->afford_queries += long(queries.size());
        tab->afford_top1 += top1, ++tab->afford_sets;
      }
      for (std::size_t k = 0; k < joints.size(); ++k) {
        const auto& p = joints[k];
        const auto& g = ex.joints[k];
        ++tab->joints;
        tab->type += p.type == g.type;
        const double ori = gmap::metrics::axis_angle_error_deg(p.axis, g.axis);
        const double ds = std::abs(double(p.state) - double(g.state));
        if (g.type == gmap::JointType::revolute) {
          ++tab->revolute;
          tab->rev_ori += ori;
          tab->rev_pos +=
              gmap::metrics::axis_position_error(p.origin, g.origin, g.axis) / ex.frame.scale;
          tab->rev_state += ds * double(g.range) * 180.0 / M_PI;
        } else {
          ++tab->prismatic;
          tab->pri_ori += ori;
          tab->pri_state += ds;
        }
      }
    }
  }
  // --categories that match nothing would give a report of zero samples: a clear error instead,
  // as seg and para give (filter_categories), before any report is written.
  if (!o.categories.empty() && t.samples == 0) {
    std::string have;
    for (const auto& c : seen) have += (have.empty() ? "" : ",") + c;
    gmap::detail::raise<gmap::runtime_error>("gmap-train eval", "no sample of --categories ",
                                             o.categories, "; the data has ", have);
  }
  auto finish = [](EvalTable& x) {
    if (x.samples) x.miou /= double(x.samples);
    if (x.revolute)
      x.rev_ori /= double(x.revolute), x.rev_pos /= double(x.revolute),
          x.rev_state /= double(x.revolute);
    if (x.prismatic) x.pri_ori /= double(x.prismatic), x.pri_state /= double(x.prismatic);
    if (x.joints) x.type /= double(x.joints);
    if (x.afford_queries)
      x.afford_acc /= double(x.afford_queries), x.afford_base /= double(x.afford_queries);
    if (x.afford_sets) x.afford_top1 /= double(x.afford_sets);
  };
  finish(t);
  for (auto& [k, v] : per_category) finish(v);
  std::ostringstream md, csv;
  auto row = [&](const std::string& name, const EvalTable& x) {
    char b[512];
    std::snprintf(b, sizeof b,
                  "| %s | %ld | %.1f | %.2f | %.3f | %.2f | %.2f | %.3f | %.1f | %.1f | %.1f | "
                  "%.1f |\n",
                  name.c_str(), x.samples, 100 * x.miou, x.rev_ori, x.rev_pos, x.rev_state,
                  x.pri_ori, x.pri_state, 100 * x.type, 100 * x.afford_acc, 100 * x.afford_top1,
                  100 * x.afford_base);
    md << b;
    csv << name << ',' << x.samples << ',' << 100 * x.miou << ',' << x.rev_ori << ',' << x.rev_pos
        << ',' << x.rev_state << ',' << x.pri_ori << ',' << x.pri_state << ',' << 100 * x.type
        << ',' << 100 * x.afford_acc << ',' << 100 * x.afford_top1 << ',' << 100 * x.afford_base
        << '\n';
  };
  std::string step = "?";
  {
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(o.weights, &meta);
    if (auto it = meta.find("train.step"); it != meta.end()) step = it->second;
    if (auto it = meta.find("train.trunk_step"); it != meta.end())
      step += ", trunk step " + it->second;
  }
  md << "# " << o.title << "\n\nweights: `" << o.weights.filename().string() << "` (training step "
     << step << "), split: `" << o.split
     << "`\n\n| set | samples | mIoU % | rev. ori ° | rev. pos | rev. state ° | "
     << "pris. ori ° | pris. state | type acc % | afford acc % | afford top-1 % | plan success % "
     << "|\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  csv << "set,samples,miou,rev_ori_deg,rev_pos,rev_state_deg,pris_ori_deg,pris_state,type_acc,"
         "afford_acc,afford_top1,plan_success\n";
  row("all", t);
  for (const auto& [k, v] : per_category) row(k, v);
  // Both reports are written to temporary files first and renamed only when both are complete,
  // so a failed write leaves neither a .tmp nor one report without the other.
  namespace fs = std::filesystem;
  const fs::path md_path = o.out.string() + ".md", csv_path = o.out.string() + ".csv";
  const fs::path md_tmp = md_path.string() + ".tmp", csv_tmp = csv_path.string() + ".tmp";
  auto fail = [&](const std::string& what) {
    std::error_code ignored;
    fs::remove(md_tmp, ignored);
    fs::remove(csv_tmp, ignored);
    gmap::detail::raise<gmap::runtime_error>("gmap-train eval", what, "; pass a writable --out");
  };
  auto write = [&](const fs::path& tmp, const std::string& text) {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f << text;
    f.close();
    if (!f) fail("cannot write " + tmp.string());
  };
  if (!o.out.parent_path().empty()) {
    std::error_code ec;
    fs::create_directories(o.out.parent_path(), ec);
    if (ec) fail("cannot create " + o.out.parent_path().string() + " (" + ec.message() + ")");
  }
  write(md_tmp, md.str());
  write(csv_tmp, csv.str());
  std::error_code ec;
  fs::rename(md_tmp, md_path, ec);
  if (!ec) fs::rename(csv_tmp, csv_path, ec);
  if (ec)
    fail("cannot rename the reports onto " + o.out.string() + ".{md,csv} (" + ec.message() + ")");
  std::fputs(md.str().c_str(), stdout);
  return t;
}

}  // namespace gmap_train
