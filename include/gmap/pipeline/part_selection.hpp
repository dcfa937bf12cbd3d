/// @file
/// gmap::select_part: which perceived part a command names ("the left door", "drawer 2", "the
/// top drawer"; the κ of eq. 9), from the parts' visible points.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/command.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// Options of select_part. The default axes are a camera's (x right, y down), so that "left" is
/// as the robot sees the object.
template <class Scalar>
struct PartSelectionOptions {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  Vec3 right = Vec3::UnitX();              ///< unit "right" direction in the cloud's frame
  Vec3 down = Vec3::UnitY();               ///< unit "down" direction in the cloud's frame
  Eigen::Index min_points = 50;            ///< parts with fewer visible points are not candidates
  Scalar column_tolerance = Scalar(0.05);  ///< parts whose centroids are this close along
                                           ///< `right` (metres) share a column for numbering
};

/// The kind of a perceived part, as a command names it: its semantic label when that says
/// "door" or "drawer" (any label containing the word, e.g. PartNet-Mobility's "rotation_door",
/// "slider_drawer"; checked for "drawer" first), otherwise its joint (revolute: door, prismatic:
/// drawer). So a sliding door (prismatic, labelled "door") is a door, and a part with no label is
/// named by how it moves.
template <class Scalar>
PartKind part_kind(const PerceivedPart<Scalar>& part) {
  if (part.semantic.find("drawer") != std::string::npos) return PartKind::drawer;
  if (part.semantic.find("door") != std::string::npos) return PartKind::door;
  return part.joint.type == JointType::prismatic ? PartKind::drawer : PartKind::door;
}

/// The index into perception.parts of the part `command` names.
///
/// Candidates are the parts with at least `min_points` points whose kind (part_kind: the
/// semantic label, else the joint type) matches the command ("part" or no part: any). They are
/// numbered
/// column by column from the left, top to bottom within a column (by their centroids), which is
/// what "door 2" counts; "left"/"right"/"top"/"bottom" take the extreme centroid; a command
/// naming no number or side takes the first.
/// @param[in] cloud       #P by 3 points
/// @param[in] perception  labels and parts of the cloud (see validate_labels)
/// @throws gmap::runtime_error when no visible part matches, or the number exceeds the matches
/// @throws gmap::invalid_argument for a perception that does not fit the cloud
template <class Scalar, class DerivedP>
std::size_t select_part(const Eigen::MatrixBase<DerivedP>& cloud,
                        const Perception<Scalar>& perception, const Command& command,
                        const PartSelectionOptions<Scalar>& options = {}) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  constexpr const char* fn = "select_part";
  if (cloud.cols() != 3)
    detail::raise<invalid_argument>(fn, "cloud has ", cloud.cols(), " columns; pass #P by 3");
  validate_labels(perception, cloud.rows(), fn);
  const std::size_t n = perception.parts.size();
  std::vector<Vec3> sum(n, Vec3::Zero());
  std::vector<Eigen::Index> count(n, 0);
  for (Eigen::Index i = 0; i < cloud.rows(); ++i)
    if (const int l = perception.part_label[std::size_t(i)]; l > 0) {
      sum[std::size_t(l - 1)] += cloud.row(i).transpose().template cast<Scalar>();
      ++count[std::size_t(l - 1)];
    }
  struct Item {
    std::size_t part;
    Scalar x, y;     // centroid along right and down
    int column = 0;  // column of the numbering, left to right
  };
  std::vector<Item> items;
  for (std::size_t k = 0; k < n; ++k) {
    if (count[k] < options.min_points) continue;
    const PartKind kind = command.part.kind;
    if ((kind == PartKind::door || kind == PartKind::drawer) &&
        part_kind(perception.parts[k]) != kind)
      continue;
    const Vec3 c = sum[k] / Scalar(count[k]);
    items.push_back({k, c.dot(options.right), c.dot(options.down), 0});
  }
  if (items.empty())
    detail::raise<runtime_error>(fn, "no part with at least ", options.min_points,
                                 " visible points matches the command (", n,
                                 " parts perceived); look from another viewpoint or name another "
                                 "kind of part");
  // Numbering: columns from left to right, each from top to bottom. Columns are formed first
  // (sorted by x; a part joins the current column while it is within column_tolerance of the
  // column's leftmost part), then sorted by (column, y); ties go to the lower part index. Both
  // orders are strict weak orderings, so the numbering does not depend on the parts' order (a
  // comparator that compares x "within a tolerance" is not one, and std::sort's result with it
  // is undefined).
  std::sort(items.begin(), items.end(),
            [](const Item& a, const Item& b) { return a.x != b.x ? a.x < b.x : a.part < b.part; });
  std::vector<int> column(items.size(), 0);
  for (std::size_t i = 1, first = 0; i < items.size(); ++i) {
    column[i] = column[i - 1];
    if (items[i].x - items[first].x > options.column_tolerance) ++column[i], first = i;
  }
  for (std::size_t i = 0; i < items.size(); ++i) items[i].column = column[i];
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    if (a.column != b.column) return a.column < b.column;
    return a.y != b.y ? a.y < b.y : a.part < b.part;
  });
  auto extreme = [&](auto key) {
    return std::min_element(items.begin(), items.end(),
                            [&](const Item& a, const Item& b) { return key(a) < key(b); })
        ->part;
  };
  switch (command.part.side) {
    case PartSide::left:
      return extreme([](const Item& a) { return a.x; });
    case PartSide::right:
      return extreme([](const Item& a) { return -a.x; });
    case PartSide::top:
      return extreme([](const Item& a) { return a.y; });
    case PartSide::bottom:
      return extreme([](const Item& a) { return -a.y; });
    default:
      break;
  }
  if (command.part.index >= 1) {
    if (std::size_t(command.part.index) > items.size())
      detail::raise<runtime_error>(fn, "the command names part ", command.part.index, " but only ",
                                   items.size(), " such parts are visible; use a number from 1 to ",
                                   items.size());
    return items[std::size_t(command.part.index) - 1].part;
  }
  return items.front().part;
}

}  // namespace gmap
