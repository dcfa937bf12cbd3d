// Consumer of gmap::embree: casts one ray at a generated object (a storage cabinet).
#include <cstdio>
#include <gmap/scene/forward_kinematics.hpp>
#include <gmap/scene/procedural_generator.hpp>
#include <gmap/scene/raycast_embree.hpp>

int main() {
  const auto obj = gmap::scene::generate_object<float>(gmap::scene::Category::storage_furniture, 1);
  const Eigen::VectorXf q = Eigen::VectorXf::Zero(Eigen::Index(obj.joints.size()));
  gmap::scene::EmbreeRaycaster rc;
  rc.set_object(obj, gmap::scene::forward_kinematics(obj, q));
  float t = 0;
  int link = -1;
  // From 5 m in front, straight at the object's origin: something is hit.
  const bool hit = rc.intersect(Eigen::Vector3f(5, 0, 0.3f), Eigen::Vector3f(-1, 0, 0), t, link);
  std::printf("gmap::embree consumer: hit %d at %.3f (link %d)\n", int(hit), t, link);
  return hit && t > 0 && t < 10 ? 0 : 1;
}
