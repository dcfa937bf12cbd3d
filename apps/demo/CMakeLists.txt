# gmap-demo: the interim main job (load or generate a cloud, normalize, patch at the paper's
# three scales, propagate features, print a summary, write out/patch_centers.ply).
add_executable(gmap-demo main.cpp)
target_link_libraries(gmap-demo PRIVATE gmap::gmap)
target_compile_definitions(gmap-demo PRIVATE GMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(gmap-demo PRIVATE -Wall -Wextra)
