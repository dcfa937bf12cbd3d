// Example 07: gmap::Pipeline with your own perception policy, in float.
//
// A robot's camera (x right, y down, z forward) sees a two-door cabinet 1 m away, both doors
// slightly ajar. Instead of GMAP's networks, the perception here is a user-written estimator in
// GMAP's two steps: segment() labels the door points from the cabinet's known layout (Seg-Net's
// job, eq. 7), and estimate_joint(κ) estimates door κ's opening angle from its points (a
// principal-axis fit; Para-Net's job, eq. 9–10). Anything with
//   gmap::Segmentation<S> segment(const gmap::PointCloud<S>&)
//   gmap::Joint<S> estimate_joint(const gmap::PointCloud<S>&, const gmap::Segmentation<S>&, int)
// plugs in the same way (the trained Seg-Net/Para-Net, a ROS service, ...). The pipeline then
// selects "the left door", takes the action from the command (80% > the current state: pull),
// scores contacts on the door, picks a collision-free grasp with FCL and plans the opening
// along the hinge (eq. 19).
//
// The example checks itself and exits 1 if anything is off: the estimated state, the chosen
// part, the action, a contact on that door, a collision-free plan whose articulated waypoints
// follow the hinge rotation written here with Eigen::AngleAxis.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "gmap/pipeline.hpp"

namespace {

using S = float;
using Vec3 = Eigen::Matrix<S, 3, 1>;
using Cloud = gmap::PointCloud<S>;

constexpr S kFront = 1.0f;                           // the cabinet's front plane, z (m)
constexpr S kHalf = 0.4f;                            // half width and half height of the front
constexpr S kDoorRange = std::numbers::pi_v<S> / 2;  // L: a door opens by 90°
constexpr S kTrueState = 0.1f;                       // both doors ajar

/// Hinge of door k (0: left, hinge on the left edge; 1: right): axis along ±y through the edge,
/// oriented so that a positive angle swings the free edge towards the camera.
gmap::Joint<S> true_hinge(int k) {
  gmap::Joint<S> j;
  j.type = gmap::JointType::revolute;
  j.axis = k == 0 ? Vec3::UnitY() : Vec3(-Vec3::UnitY());
  j.origin = Vec3(k == 0 ? -kHalf : kHalf, 0, kFront);
  j.range = kDoorRange;
  j.state = kTrueState;
  return j;
}

/// The cabinet as the camera sees it: two ajar doors (each 40 × 80 cm, a 2 cm grid), the two side
/// panels and the top panel (40 cm deep). Rows: points; `truth` gets 0 (static), 1 or 2 (doors).
Cloud cabinet_cloud(std::vector<int>& truth) {
  std::vector<Vec3> pts;
  for (int k = 0; k < 2; ++k) {
    const gmap::Joint<S> hinge = true_hinge(k);
    const Eigen::AngleAxis<S> ajar(hinge.state * hinge.range, hinge.axis);
    for (S u = 0.01f; u < kHalf; u += 0.02f)  // from the hinge towards the free edge
      for (S y = -kHalf + 0.01f; y < kHalf; y += 0.02f) {
        const Vec3 closed(hinge.origin.x() + (k == 0 ? u : -u), y, kFront);
        pts.push_back(ajar * (closed - hinge.origin) + hinge.origin);
        truth.push_back(k + 1);
      }
  }
  for (S z = kFront + 0.01f; z < kFront + 0.4f; z += 0.02f) {
    for (S y = -kHalf; y < kHalf; y += 0.02f)
      for (S x : {-kHalf - 0.02f, kHalf + 0.02f}) pts.push_back(Vec3(x, y, z)), truth.push_back(0);
    for (S x = -kHalf; x < kHalf; x += 0.02f)
      pts.push_back(Vec3(x, -kHalf - 0.02f, z)), truth.push_back(0);
  }
  Cloud c(Eigen::Index(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) c.row(Eigen::Index(i)) = pts[i].transpose();
  return c;
}

/// Your perception policy. segment(): a point in front of the cabinet's front plane (or on it)
/// and inside the front's outline belongs to the door on its side (instances 1 and 2, both
/// "door"; no point features). estimate_joint(κ): the hinge is known from the cabinet's model,
/// the state is estimated from door κ's points: the angle of their principal direction in the
/// x–z plane, over the range.
struct CabinetPerception {
  int segment_calls = 0, joint_calls = 0;

  gmap::Segmentation<S> segment(const Cloud& cloud) {
    ++segment_calls;
    gmap::Segmentation<S> seg;
    seg.semantic = {"door", "door"};
    seg.part_label.assign(std::size_t(cloud.rows()), 0);
    for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
      const Vec3 q = cloud.row(i).transpose();
      if (q.z() <= kFront + 1e-3f && std::abs(q.x()) < kHalf + 1e-3f &&
          std::abs(q.y()) < kHalf + 1e-3f)
        seg.part_label[std::size_t(i)] = q.x() < 0 ? 1 : 2;
    }
    return seg;
  }

  gmap::Joint<S> estimate_joint(const Cloud& cloud, const gmap::Segmentation<S>& seg, int kappa) {
    ++joint_calls;
    Eigen::Matrix<S, 2, 2> cov = Eigen::Matrix<S, 2, 2>::Zero();
    Eigen::Matrix<S, 2, 1> mean = Eigen::Matrix<S, 2, 1>::Zero();
    int n = 0;
    for (Eigen::Index i = 0; i < cloud.rows(); ++i)
      if (seg.part_label[std::size_t(i)] == kappa)
        mean += Eigen::Matrix<S, 2, 1>(cloud(i, 0), cloud(i, 2)), ++n;
    mean /= S(n);
    for (Eigen::Index i = 0; i < cloud.rows(); ++i)
      if (seg.part_label[std::size_t(i)] == kappa) {
        const Eigen::Matrix<S, 2, 1> d = Eigen::Matrix<S, 2, 1>(cloud(i, 0), cloud(i, 2)) - mean;
        cov += d * d.transpose();
      }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<S, 2, 2>> eig(cov);
    Eigen::Matrix<S, 2, 1> dir = eig.eigenvectors().col(1);  // the largest eigenvalue's
    const int k = kappa - 1;
    if ((k == 0) != (dir.x() > 0)) dir = -dir;  // from the hinge to the free edge
    gmap::Joint<S> j = true_hinge(k);
    j.state = std::atan2(-dir.y(), std::abs(dir.x())) / j.range;  // z towards the camera: open
    return j;
  }
};

int failures = 0;
void expect(bool ok, const char* what) {
  std::printf("  [%s] %s\n", ok ? "ok" : "FAILED", what);
  failures += !ok;
}

}  // namespace

int main() {
  std::vector<int> truth;
  const Cloud cloud = cabinet_cloud(truth);
  std::printf("cabinet: %ld points, doors ajar at s = %.2f\n", long(cloud.rows()), kTrueState);

  gmap::Pipeline<S, CabinetPerception> pipeline{CabinetPerception{}};
  const auto command = gmap::Command::parse("open the left door to 80%");
  const gmap::PipelineResult<S> r = pipeline.run(cloud, command);

  std::printf("perceived state of the left door %.4f; part %zu, %ld points; %zu candidates\n",
              double(r.perception.parts[0].joint.state), r.part, long(r.part_points), r.candidates);
  std::printf("plan: %zu waypoints, %s\n", r.plan.waypoints.size(),
              r.found ? "collision-free contact found" : "no collision-free contact");

  expect(pipeline.perceiver().segment_calls == 1 && pipeline.perceiver().joint_calls == 2,
         "the policy segmented once and estimated each door's joint once");
  expect(std::abs(r.perception.parts[0].joint.state - kTrueState) < 0.01f,
         "the estimated door state is within 0.01 of the truth");
  expect(r.part == 0, "\"the left door\" is door 1 (hinge at x = -0.4)");
  expect(r.action == gmap::ContactMode::pull, "opening to 80% from 10% is a pull");
  expect(r.found && r.check.collision_free, "a collision-free plan");
  if (!r.found) return 1;
  Eigen::Index nearest = 0;
  (cloud.rowwise() - r.T_contact.translation().transpose())
      .rowwise()
      .squaredNorm()
      .minCoeff(&nearest);
  expect(truth[std::size_t(nearest)] == 1, "the contact is on the left door");
  // eq. 19 written independently: p(s) = R(axis, (s − s0)·L)(p0 − u) + u.
  const Vec3 p0 = r.T_contact.translation();
  S worst = 0, last = -1;
  for (const auto& w : r.plan.waypoints) {
    if (w.phase != gmap::PlanPhase::articulate) continue;
    const Eigen::AngleAxis<S> rot((w.state - r.joint.state) * r.joint.range, r.joint.axis);
    const Vec3 expected = rot * (p0 - r.joint.origin) + r.joint.origin;
    worst = std::max(worst, (w.T_world_ee.isometry().translation() - expected).norm());
    last = w.state;
  }
  std::printf("articulated waypoints: largest deviation from eq. 19 %.2e m, last state %.3f\n",
              double(worst), double(last));
  expect(worst < 1e-4f, "the gripper follows the hinge rotation (eq. 19) within 0.1 mm");
  expect(std::abs(last - 0.8f) < 1e-5f, "the motion ends at the commanded 80%");
  std::printf("%s\n", failures ? "FAILED" : "all checks passed");
  return failures ? 1 : 0;
}
