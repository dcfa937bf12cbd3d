/// @file
/// gmap-train eval: the paper's Table 1 metrics of a weights file on a dataset split, written as
/// Markdown and CSV (atomically). Segmentation: per sample, the mean over the true labels
/// (static and every visible part) of the IoU with the predicted instance matched to it
/// (greedy by IoU, one prediction per true label), averaged over samples. Joint parameters:
/// Para-Net on the true part masks (the paper's Para-Net is conditioned on the selected part),
/// revolute orientation (°), position (axis-point to true axis line, normalized cloud units),
/// state (|Δs|·L in °), prismatic orientation (°) and state (|Δs|, normalized), type accuracy.
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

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
  long samples = 0, revolute = 0, prismatic = 0, joints = 0;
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
  for (const auto& path : samples) {
    gmap::io::SampleRecord r;
    try {
      r = gmap::io::read_sample(path);
    } catch (const std::exception& e) {
      gmap::detail::raise<gmap::runtime_error>("gmap-train eval", "cannot read the sample ",
                                               path.string(), " (", e.what(),
                                               "); regenerate it or drop it from the split file");
    }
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
    std::vector<gmap::Joint<float>> joints;
    if (!ex.kappas.empty()) {
      gmap::model::SegmentationOutput<float> truth = seg;
      truth.part_label = ex.labels;
      joints = net.estimate_joints(truth, ex.kappas);
    }
    for (EvalTable* tab : tabs) {
      tab->miou += miou;
      ++tab->samples;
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
  auto finish = [](EvalTable& x) {
    if (x.samples) x.miou /= double(x.samples);
    if (x.revolute)
      x.rev_ori /= double(x.revolute), x.rev_pos /= double(x.revolute),
          x.rev_state /= double(x.revolute);
    if (x.prismatic) x.pri_ori /= double(x.prismatic), x.pri_state /= double(x.prismatic);
    if (x.joints) x.type /= double(x.joints);
  };
  finish(t);
  for (auto& [k, v] : per_category) finish(v);
  std::ostringstream md, csv;
  auto row = [&](const std::string& name, const EvalTable& x) {
    char b[512];
    std::snprintf(b, sizeof b, "| %s | %ld | %.1f | %.2f | %.3f | %.2f | %.2f | %.3f | %.1f |\n",
                  name.c_str(), x.samples, 100 * x.miou, x.rev_ori, x.rev_pos, x.rev_state,
                  x.pri_ori, x.pri_state, 100 * x.type);
    md << b;
    csv << name << ',' << x.samples << ',' << 100 * x.miou << ',' << x.rev_ori << ',' << x.rev_pos
        << ',' << x.rev_state << ',' << x.pri_ori << ',' << x.pri_state << ',' << 100 * x.type
        << '\n';
  };
  md << "# " << o.title << "\n\nweights: `" << o.weights.filename().string() << "`, split: `"
     << o.split << "`\n\n| set | samples | mIoU % | rev. ori ° | rev. pos | rev. state ° | "
     << "pris. ori ° | pris. state | type acc % |\n|---|---|---|---|---|---|---|---|---|\n";
  csv << "set,samples,miou,rev_ori_deg,rev_pos,rev_state_deg,pris_ori_deg,pris_state,type_acc\n";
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
