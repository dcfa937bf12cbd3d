# Kinematics examples (included by examples/CMakeLists.txt).
gmap_add_example(03_revolute_trajectory 03_revolute_trajectory.cpp)
