# loss/ examples (included by examples/CMakeLists.txt).
gmap_add_example(06_joint_parameter_head_training 06_joint_parameter_head_training.cpp)
