/// @file
/// gmap_data::PartCollisions: which links of an articulated object intersect at a joint vector,
/// so that gmap-data draws only joint states a real object can take (two doors sharing a
/// divider, opened past 90°, would pass through each other; so would a door swung over an
/// open drawer of the next column).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <utility>
#include <vector>

#include "gmap/collision/rigid_meshes.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"

namespace gmap_data {

/// The links of one object as FCL meshes, built once. Pairs that can never change relative pose
/// (links joined only by fixed joints) are never checked, nor are pairs that already intersect
/// with every movable joint closed (s = 0): models often have parts that touch at rest
/// (PartNet-Mobility meshes overlap at hinges, handles sit on doors), and those contacts are not
/// what the state sampling must avoid. Not thread-safe (one per worker).
class PartCollisions {
 public:
  using Object = gmap::scene::ArticulatedObject<double>;

  explicit PartCollisions(const Object& obj) : obj_(&obj) {
    const std::size_t n = obj.links.size();
    for (std::size_t l = 0; l < n; ++l) {
      meshes_.add_body();
      for (const auto& m : obj.links[l].meshes) meshes_.add_mesh(l, m.V, m.F);
    }
    meshes_.finalize();
    // Rigid groups: a link belongs to the nearest ancestor reached through a movable joint (the
    // root for links fixed to it).
    std::vector<int> group(n, -1);
    for (std::size_t l = 0; l < n; ++l) {
      int link = int(l);
      for (;;) {
        const int j = obj.parent_joint(link);
        if (j < 0 || gmap::scene::is_movable(obj.joints[std::size_t(j)].type)) break;
        link = obj.joints[std::size_t(j)].parent;
      }
      group[l] = link;
    }
    const Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
    const auto T0 =
        gmap::scene::forward_kinematics(obj, gmap::scene::joint_positions_from_states(obj, s0));
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = a + 1; b < n; ++b)
        if (group[a] != group[b] && !meshes_.intersects(a, T0[a], b, T0[b]))
          pairs_.emplace_back(a, b);
  }

  /// The checked pairs (a < b) that intersect at joint vector q (#joints).
  std::vector<std::pair<std::size_t, std::size_t>> intersecting(const Eigen::VectorXd& q) {
    const auto T = gmap::scene::forward_kinematics(*obj_, q);
    std::vector<std::pair<std::size_t, std::size_t>> hits;
    for (const auto& [a, b] : pairs_)
      if (meshes_.intersects(a, T[a], b, T[b])) hits.emplace_back(a, b);
    return hits;
  }

  /// The link pairs (a < b) checked per query.
  const std::vector<std::pair<std::size_t, std::size_t>>& pairs() const { return pairs_; }
  /// Number of link pairs checked per query.
  std::size_t checked_pairs() const { return pairs_.size(); }

 private:
  const Object* obj_;
  gmap::RigidMeshes<double> meshes_;
  std::vector<std::pair<std::size_t, std::size_t>> pairs_;
};

/// Joint states s (#joints, movable entries in [0, 1]) at which no checked pair of parts
/// intersects: the draw of `draw(s)` is kept if it is free, else redrawn up to `redraws` times;
/// if every draw collides, the last one is kept and, pair by pair, the state of the open joint
/// nearest above the later link of the pair (else the earlier link) is halved (set to 0 below
/// 1/64) until nothing intersects. All joints closed is free by construction, so this ends.
/// @return the number of draws made (1 when the first was free)
template <class Draw>
int draw_free_states(const PartCollisions::Object& obj, PartCollisions& parts, Draw&& draw,
                     Eigen::VectorXd& s, int redraws = 16) {
  const auto hits_at = [&] {
    return parts.intersecting(gmap::scene::joint_positions_from_states(obj, s));
  };
  int draws = 0;
  std::vector<std::pair<std::size_t, std::size_t>> hits;
  do {
    draw(s);
    ++draws;
    hits = hits_at();
  } while (!hits.empty() && draws <= redraws);
  // The open movable joint nearest above `link`, or -1.
  const auto open_joint_above = [&](int link) {
    for (int j; (j = obj.parent_joint(link)) >= 0; link = obj.joints[std::size_t(j)].parent)
      if (gmap::scene::is_movable(obj.joints[std::size_t(j)].type) && s[j] != 0.0) return j;
    return -1;
  };
  while (!hits.empty()) {
    int j = open_joint_above(int(hits.front().second));
    if (j < 0) j = open_joint_above(int(hits.front().first));
    if (j < 0) break;  // both links at rest: their pair is not checked, cannot happen
    s[j] = s[j] > 1.0 / 64 ? 0.5 * s[j] : 0.0;
    hits = hits_at();
  }
  return draws;
}

}  // namespace gmap_data
