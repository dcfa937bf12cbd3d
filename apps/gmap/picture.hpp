// The gmap tool's picture (issue 20, §3): what was understood and what will be done, drawn from
// the camera's viewpoint. The cloud coloured by part (legend in a panel at the right), every part's
// joint axis as an arrow; with a plan, the affordance heat map on the commanded part, its range
// (the contact's path over the whole range: an arc for a hinge, a segment for a slide), the
// gripper's path, the gripper at three moments (approach start, contact, end of the motion) and the
// contact. Draw order, back to front: cloud (z-tested), range, path, grippers, axes, contact; so
// the contact's pixel is always the contact colour and an axis shows over the cloud and grippers.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/kinematics/so3.hpp"
#include "raster.hpp"

namespace gmap_tool {

/// Colours, shared with labels.ply and checked by tests/apps/gmap_tool.cpp.
namespace colour {
inline constexpr Rgb background{255, 255, 255};
inline constexpr Rgb static_part{165, 165, 165};
/// Parts 1, 2, ... (Tableau 10 without its red and grey, kept for the overlays).
inline constexpr Rgb parts[8] = {{31, 119, 180}, {255, 127, 14},  {44, 160, 44},  {148, 103, 189},
                                 {140, 86, 75},  {227, 119, 194}, {188, 189, 34}, {23, 190, 207}};
inline constexpr Rgb axis{220, 20, 20};
inline constexpr Rgb range{250, 170, 0};
inline constexpr Rgb path{200, 0, 200};
inline constexpr Rgb contact{0, 200, 0};
inline constexpr Rgb gripper[3] = {
    {100, 100, 100}, {20, 20, 20}, {0, 70, 160}};  // dashed, solid, solid
inline constexpr Rgb text{0, 0, 0};
inline Rgb part(int label) { return label <= 0 ? static_part : parts[(label - 1) % 8]; }
/// Viridis-like ramp for t in [0, 1] (dark violet, teal, yellow).
inline Rgb heat(double t) {
  static constexpr double k[3][3] = {{68, 1, 84}, {33, 145, 140}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 2;
  const int i = std::min(1, int(t));
  const double f = t - i;
  auto mix = [&](int c) {
    return std::uint8_t(std::lround(k[i][c] + f * (k[i + 1][c] - k[i][c])));
  };
  return {mix(0), mix(1), mix(2)};
}
}  // namespace colour

/// A part as the picture shows it.
struct PicturePart {
  int label = 0;              ///< 1..K
  std::string name;           ///< legend text, ASCII ("door, revolute")
  gmap::Joint<double> joint;  ///< in the cloud's frame
};

/// What the picture shows. Points and poses in the cloud's frame (the frame the view looks from).
struct PictureInput {
  const gmap::RowMatrix<double>* cloud = nullptr;  ///< #P × 3
  std::vector<int> label;                          ///< #P: 0 static, k part k
  std::vector<PicturePart> parts;
  std::string title;  ///< bottom line (the command and its outcome), ASCII
  // The plan (commanded == 0: none).
  int commanded = 0;                      ///< label of the commanded part
  std::vector<Eigen::Index> scored_rows;  ///< rows of the commanded part's points
  std::vector<double> score;              ///< their affordance scores (heat map)
  const gmap::Plan<double>* plan = nullptr;
  Eigen::Isometry3d T_contact = Eigen::Isometry3d::Identity();
  gmap::GripperGeometry<double> gripper;
};

/// A view in which the whole cloud fits: the cloud's own optical frame when every point is in
/// front of it (z > 0, a camera's cloud), else a camera 3 radii behind the centroid along −z
/// looking along +z. Focal length: the largest that keeps every point 5% inside the image.
inline View fit_view(const gmap::RowMatrix<double>& P, int width = 640, int height = 480) {
  View v;
  v.width = width, v.height = height;
  v.cx = (width - 1) / 2.0, v.cy = (height - 1) / 2.0;
  bool in_front = P.rows() > 0;
  for (Eigen::Index i = 0; i < P.rows() && in_front; ++i) in_front = P(i, 2) > 0.05;
  if (!in_front && P.rows() > 0) {
    const Eigen::RowVector3d c = P.colwise().mean();
    const double r = std::max(1e-3, (P.rowwise() - c).rowwise().norm().maxCoeff());
    v.T_view_cloud.translation() = -(c.transpose() - 3 * r * Eigen::Vector3d::UnitZ());
  }
  double tx = 1e-6, ty = 1e-6;  // largest |x/z|, |y/z| about the principal point
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d x = v.T_view_cloud * Eigen::Vector3d(P.row(i).transpose());
    tx = std::max(tx, std::abs(x.x() / x.z())), ty = std::max(ty, std::abs(x.y() / x.z()));
  }
  v.fx = v.fy = std::min(0.45 * width / tx, 0.45 * height / ty);
  return v;
}

/// The view zoomed (a crop of its image, scaled) so that the cloud fills a width × height
/// picture with a margin: the same viewpoint and rotation, other intrinsics.
/// `extra`: more points to keep in the picture (the plan's gripper, the axes' ends).
inline View zoom_to(const View& v, const gmap::RowMatrix<double>& P, int width = 800,
                    int height = 600, const std::vector<Eigen::Vector3d>& extra = {}) {
  double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
  auto add = [&](const Eigen::Vector3d& p) {
    if (const auto x = v.project(p)) {
      u0 = std::min(u0, x->x()), u1 = std::max(u1, x->x());
      v0 = std::min(v0, x->y()), v1 = std::max(v1, x->y());
    }
  };
  for (Eigen::Index i = 0; i < P.rows(); ++i) add(P.row(i).transpose());
  for (const auto& p : extra) add(p);
  View z = v;
  z.width = width, z.height = height;
  if (!(u1 > u0) || !(v1 > v0)) return z;
  const double aspect = double(width) / height, margin = 1.16;
  const double cw = std::max(u1 - u0, (v1 - v0) * aspect) * margin, ch = cw / aspect;
  const double uc = (u0 + u1) / 2, vc = (v0 + v1) / 2, k = width / cw;
  z.fx = v.fx * k, z.fy = v.fy * k;
  z.cx = (v.cx - (uc - cw / 2)) * k, z.cy = (v.cy - (vc - ch / 2)) * k;
  return z;
}

namespace detail {

/// The 8 corners of a box of `size` centred at `centre` in the gripper frame, posed by T; corner
/// k has bit 0, 1, 2 of k set on the +x, +y, +z side.
inline std::array<Eigen::Vector3d, 8> box_corners(const Eigen::Isometry3d& T,
                                                  const Eigen::Vector3d& centre,
                                                  const Eigen::Vector3d& size) {
  std::array<Eigen::Vector3d, 8> corner;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d s((k & 1) ? 0.5 : -0.5, (k & 2) ? 0.5 : -0.5, (k & 4) ? 0.5 : -0.5);
    corner[std::size_t(k)] = T * (centre + s.cwiseProduct(size));
  }
  return corner;
}

/// The palm's centre in the gripper frame G (behind the fingers, as gmap::Gripper places it).
inline Eigen::Vector3d palm_centre(const gmap::GripperGeometry<double>& g) {
  return Eigen::Vector3d(0, 0, -g.finger_size.z() / 2 - g.palm_size.z() / 2);
}

/// The 12 edges of a box of `size` centred at `centre` in the gripper frame, posed by T.
inline void draw_box(Canvas& c, const View& view, const Eigen::Isometry3d& T,
                     const Eigen::Vector3d& centre, const Eigen::Vector3d& size, Rgb colour,
                     int dash) {
  const auto corner = box_corners(T, centre, size);
  for (std::size_t a = 0; a < 8; ++a)
    for (int bit = 1; bit < 8; bit <<= 1)
      if (!(a & bit)) draw_segment(c, view, corner[a], corner[a | bit], 2, colour, dash);
}

/// The gripper of gmap/collision/gripper.hpp (palm behind, two fingers along ±y) at pose T.
inline void draw_gripper(Canvas& c, const View& view, const Eigen::Isometry3d& T,
                         const gmap::GripperGeometry<double>& g, Rgb colour, int dash) {
  const Eigen::Vector3d& f = g.finger_size;
  const Eigen::Vector3d& p = g.palm_size;
  const double y = g.opening / 2 + f.y() / 2;
  draw_box(c, view, T, palm_centre(g), p, colour, dash);
  draw_box(c, view, T, Eigen::Vector3d(0, y, 0), f, colour, dash);
  draw_box(c, view, T, Eigen::Vector3d(0, -y, 0), f, colour, dash);
}

/// The arrow of a joint axis: a segment along the axis over the part's extent, through the foot
/// of the part's centroid on the axis line (revolute) or through the centroid (prismatic), with a
/// head at its +axis end. Returns its two ends.
inline std::pair<Eigen::Vector3d, Eigen::Vector3d> axis_segment(const gmap::RowMatrix<double>& P,
                                                                const std::vector<int>& label,
                                                                const PicturePart& part) {
  const auto& j = part.joint;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int n = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (label[std::size_t(i)] == part.label) centroid += P.row(i).transpose(), ++n;
  if (n > 0) centroid /= n;
  const Eigen::Vector3d base =
      j.type == gmap::JointType::revolute
          ? Eigen::Vector3d(j.origin + (centroid - j.origin).dot(j.axis) * j.axis)
          : centroid;
  double lo = 0, hi = 0;  // the part's extent along the axis about `base`
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (label[std::size_t(i)] == part.label) {
      const double t = (P.row(i).transpose() - base).dot(j.axis);
      lo = std::min(lo, t), hi = std::max(hi, t);
    }
  const double half = std::max(0.05, 0.6 * (hi - lo) + 0.02);
  const double mid = (lo + hi) / 2;
  return {base + (mid - half) * j.axis, base + (mid + half) * j.axis};
}

}  // namespace detail

namespace detail {

/// The picture: the view, a legend panel right of it and the title in a bar below, so that
/// nothing of the view is covered (pixel (u, v) of the view is pixel (u, v) of the picture).
inline Canvas with_legend(const Canvas& view, const PictureInput& in) {
  struct Entry {
    Rgb colour;
    std::string text;
    bool heat = false;
  };
  const bool plan = in.plan && !in.plan->waypoints.empty();
  std::vector<Entry> legend{{colour::static_part, "static"}};
  for (const auto& p : in.parts)
    if (p.label != in.commanded || in.score.empty())
      legend.push_back({colour::part(p.label), std::to_string(p.label) + " " + p.name});
    else
      legend.push_back({{}, std::to_string(p.label) + " " + p.name + ": affordance", true});
  legend.push_back({colour::axis, "joint axis"});
  if (plan) {
    legend.push_back({colour::range, "range of the joint"});
    legend.push_back({colour::path, "gripper path"});
    legend.push_back({colour::gripper[0], "gripper: start (dashed)"});
    legend.push_back({colour::gripper[1], "gripper: contact"});
    legend.push_back({colour::gripper[2], "gripper: end"});
    legend.push_back({colour::contact, "contact"});
  }
  const int scale = view.width() >= 1000 ? 2 : 1, lh = Canvas::text_height(scale) + 6 * scale;
  const int sw = 10 * scale;
  int wmax = 0;
  for (const auto& e : legend) wmax = std::max(wmax, Canvas::text_width(e.text, scale));
  const int panel = sw + wmax + 24;
  const int title_h = in.title.empty() ? 0 : Canvas::text_height(scale) + 10;
  const int height = std::max(view.height(), int(legend.size()) * lh + 12);
  Canvas c(view.width() + panel, height + title_h, colour::background);
  for (int v = 0; v < view.height(); ++v)
    for (int u = 0; u < view.width(); ++u) c.set(u, v, view.at(u, v));
  c.rect(view.width(), 0, view.width(), height - 1, {0, 0, 0});  // the view's right edge
  const int x0 = view.width() + 8;
  for (std::size_t k = 0; k < legend.size(); ++k) {
    const int y = 8 + int(k) * lh;
    if (legend[k].heat)
      for (int x = 0; x < sw; ++x)
        c.rect(x0 + x, y, x0 + x, y + lh - 4, colour::heat(double(x) / (sw - 1)));
    else
      c.rect(x0, y, x0 + sw, y + lh - 4, legend[k].colour);
    c.text(x0 + sw + 6, y + 2, legend[k].text, colour::text, scale);
  }
  if (title_h > 0) {
    c.rect(0, height, c.width() - 1, height, {0, 0, 0});
    c.text(6, height + 5, in.title, colour::text, scale);
  }
  return c;
}

}  // namespace detail

/// Where the contact is at joint state s of the commanded part (the range drawn: s from 0 to 1).
inline Eigen::Vector3d contact_at(const gmap::Joint<double>& j, const Eigen::Vector3d& p0,
                                  double s) {
  const double d = (s - j.state) * j.range;
  if (j.type == gmap::JointType::prismatic) return p0 + d * j.axis;
  return j.origin + Eigen::AngleAxisd(d, j.axis) * (p0 - j.origin);
}

/// What the picture must show besides the cloud: the ends of every axis arrow and, with a plan,
/// the corners of the gripper's palm at every waypoint and the commanded part's range.
inline std::vector<Eigen::Vector3d> picture_extent(const PictureInput& in) {
  std::vector<Eigen::Vector3d> e;
  for (const auto& p : in.parts) {
    const auto [a, b] = detail::axis_segment(*in.cloud, in.label, p);
    e.push_back(a), e.push_back(b);
  }
  if (!in.plan) return e;
  for (const auto& p : in.parts)
    if (p.label == in.commanded)
      for (int k = 0; k <= 48; ++k)
        e.push_back(contact_at(p.joint, in.T_contact.translation(), k / 48.0));
  for (const auto& w : in.plan->waypoints)
    for (const auto& x : detail::box_corners(w.T_world_ee.isometry(),
                                             detail::palm_centre(in.gripper), in.gripper.palm_size))
      e.push_back(x);
  return e;
}

/// Draws the picture (see the file comment) in `view`.
inline Canvas draw_picture(const PictureInput& in, const View& view) {
  const auto& P = *in.cloud;
  Canvas c(view.width, view.height, colour::background);
  // The cloud, z-tested; the commanded part by its affordance score when there is a plan.
  const int radius =
      std::clamp(int(std::lround(0.7 * std::sqrt(double(view.width) * view.height /
                                                 std::max<Eigen::Index>(1, P.rows())))),
                 1, 4);
  std::vector<double> heat(std::size_t(P.rows()), -1);
  if (!in.score.empty()) {
    const auto [mn, mx] = std::minmax_element(in.score.begin(), in.score.end());
    for (std::size_t k = 0; k < in.scored_rows.size(); ++k)
      heat[std::size_t(in.scored_rows[k])] = *mx > *mn ? (in.score[k] - *mn) / (*mx - *mn) : 1.0;
  }
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const auto x = view.project(P.row(i).transpose());
    if (!x) continue;
    const double h = heat[std::size_t(i)];
    c.splat(x->x(), x->y(), x->z(), radius,
            h >= 0 ? colour::heat(h) : colour::part(in.label[std::size_t(i)]));
  }
  // The plan: range, path, the gripper at three moments.
  const gmap::Plan<double>* plan = in.plan;
  if (plan && !plan->waypoints.empty()) {
    const PicturePart* cmd = nullptr;
    for (const auto& p : in.parts)
      if (p.label == in.commanded) cmd = &p;
    if (cmd) {
      const auto& j = cmd->joint;
      const Eigen::Vector3d p0 = in.T_contact.translation();
      auto at_state = [&](double s) { return contact_at(j, p0, s); };
      const int n = j.type == gmap::JointType::revolute ? 48 : 1;
      for (int k = 0; k < n; ++k)
        draw_segment(c, view, at_state(double(k) / n), at_state(double(k + 1) / n), 5,
                     colour::range, j.type == gmap::JointType::revolute ? 0 : 8);
    }
    const auto& w = plan->waypoints;
    for (std::size_t k = 0; k + 1 < w.size(); ++k)
      draw_segment(c, view, w[k].T_world_ee.translation(), w[k + 1].T_world_ee.translation(), 2,
                   colour::path);
    std::size_t contact = 0, end = w.size() - 1;  // the approach ends at the contact
    for (std::size_t k = 0; k < w.size(); ++k) {
      if (w[k].phase == gmap::PlanPhase::approach) contact = k;
      if (w[k].phase == gmap::PlanPhase::articulate) end = k;
    }
    const std::size_t moment[3] = {0, contact, end};
    for (int m = 0; m < 3; ++m)
      detail::draw_gripper(c, view, w[moment[m]].T_world_ee.isometry(), in.gripper,
                           colour::gripper[m], m == 0 ? 5 : 0);
  }
  // Every part's axis, then the contact on top.
  for (const auto& p : in.parts) {
    const auto [a, b] = detail::axis_segment(P, in.label, p);
    draw_segment(c, view, a, b, 3, colour::axis);
    const auto pa = view.project(a), pb = view.project(b);
    if (pa && pb) {
      const Eigen::Vector2d d = (pb->head<2>() - pa->head<2>());
      const double len = d.norm();
      if (len > 4) {
        const Eigen::Vector2d t = d / len, nrm(-t.y(), t.x());
        const double s = std::min(14.0, 0.4 * len);
        for (int side : {-1, 1}) {
          const Eigen::Vector2d q = pb->head<2>() - s * t + side * 0.5 * s * nrm;
          c.line(pb->x(), pb->y(), q.x(), q.y(), 3, colour::axis);
        }
      }
    }
  }
  if (plan && !plan->waypoints.empty())
    if (const auto x = view.project(in.T_contact.translation())) {
      c.ring(x->x(), x->y(), 6, 9, colour::contact);
      c.disc(x->x(), x->y(), 3, colour::contact);
    }
  return detail::with_legend(c, in);
}

}  // namespace gmap_tool
