# slampost::core: the library. One static library; sources grouped by area.
add_library(slampost_core STATIC
  core/error.cpp core/memory.cpp core/parallel.cpp core/point_cloud.cpp core/trajectory.cpp
  io/file.cpp io/cloud_io.cpp io/ply.cpp io/pcd.cpp io/text.cpp io/trajectory_io.cpp
  search/kdtree.cpp search/spacing.cpp search/cell_grid.cpp
  filters/outlier.cpp filters/vslam.cpp
  sim/shapes.cpp sim/raycast.cpp sim/scene.cpp sim/simulator.cpp
  align/align.cpp
  metrics/metrics.cpp
  upsample/mls.cpp
  octomap/occupancy.cpp
  pipeline/pipeline.cpp pipeline/sweep.cpp pipeline/plot.cpp)
add_library(slampost::core ALIAS slampost_core)
target_include_directories(slampost_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_include_directories(slampost_core SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR} ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(slampost_core PUBLIC Eigen3::Eigen PRIVATE TBB::tbb liblzf::liblzf ${OCTOMAP_LIBRARIES} yaml-cpp nlohmann_json::nlohmann_json)
set_target_properties(slampost_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
slampost_warnings(slampost_core)
# The library never reads errno from <cmath>: let sqrt & co. compile to single instructions.
target_compile_options(slampost_core PRIVATE -fno-math-errno)
# PNG plots of the sweep (stb_image_write from Debian's libstb-dev; optional).
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb)
if(STB_INCLUDE_DIR)
  target_include_directories(slampost_core SYSTEM PRIVATE ${STB_INCLUDE_DIR})
  target_compile_definitions(slampost_core PRIVATE SLAMPOST_HAVE_STB=1)
else()
  message(STATUS "stb_image_write.h not found: sweep plots disabled (apt-get install libstb-dev)")
endif()
