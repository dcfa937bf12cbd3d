# One test per kinematics header: tests/kinematics/<header>.cpp becomes test_kinematics_<header>.
foreach(stem so3 se3 se3_interpolate joint joint_trajectory time_scaling plan push_pull command)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stem}.cpp)
    gmap_add_test(test_kinematics_${stem} ${stem}.cpp)
    # GCC 12 reports a false -Warray-bounds inside Eigen's SSE loads of fixed 3-vectors of float.
    target_compile_options(test_kinematics_${stem} PRIVATE -Wno-array-bounds)
  endif()
endforeach()

# The KDL comparison on a real PartNet-Mobility URDF needs urdfdom and kdl_parser (installed by
# scripts/install_deps.sh: liburdfdom-dev, libkdl-parser-dev, liborocos-kdl-dev).
find_package(urdfdom QUIET CONFIG)
find_path(GMAP_KDL_PARSER_INCLUDE kdl_parser/kdl_parser.hpp)
find_path(GMAP_KDL_INCLUDE kdl/tree.hpp)
find_path(GMAP_TINYXML_INCLUDE tinyxml.h)
find_library(GMAP_KDL_PARSER_LIB kdl_parser)
find_library(GMAP_OROCOS_KDL_LIB orocos-kdl)
find_library(GMAP_URDFDOM_MODEL_LIB urdfdom_model)
if(urdfdom_FOUND AND GMAP_KDL_PARSER_INCLUDE AND GMAP_KDL_INCLUDE AND GMAP_TINYXML_INCLUDE
   AND GMAP_KDL_PARSER_LIB AND GMAP_OROCOS_KDL_LIB AND GMAP_URDFDOM_MODEL_LIB
   AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/urdf_kdl.cpp)
  gmap_add_test(test_kinematics_urdf_kdl urdf_kdl.cpp
    LIBS ${GMAP_KDL_PARSER_LIB} ${GMAP_OROCOS_KDL_LIB} ${GMAP_URDFDOM_MODEL_LIB})
  target_include_directories(test_kinematics_urdf_kdl PRIVATE ${urdfdom_INCLUDE_DIRS}
    ${GMAP_KDL_PARSER_INCLUDE} ${GMAP_KDL_INCLUDE} ${GMAP_TINYXML_INCLUDE})
else()
  gmap_optional_missing("urdfdom/kdl_parser not found; test_kinematics_urdf_kdl skipped "
                 "(install liburdfdom-dev libkdl-parser-dev liborocos-kdl-dev)")
endif()
