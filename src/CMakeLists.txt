# The library: one static library per area, with its dependencies declared (docs/DESIGN.md,
# "Areas and layers"). Each area compiles against a staged include tree that holds only its own
# public headers (build/area-include/<area>/slampost/<area> -> include/slampost/<area>); the
# headers of the areas it depends on arrive through their targets. An include of an area that is
# not a declared dependency (an upward include) therefore fails to build.
#
#   core                      cloud, trajectory, errors, parallel backend, memory, random
#   io, search                -> core
#   filters, metrics,
#   upsample                  -> search
#   align                     -> core
#   octomap, sim              -> io, search
#   mesh                      -> search (Qhull's Delaunay, Boost.Graph's max-flow)
#   render                    -> io (stb)
#   planning                  -> octomap (OMPL)
#   pipeline                  -> all of the above
#   sweep                     -> pipeline (MPI, optional: the only target that links it)
#   report                    -> sweep, render (three.js, Chart.js embedded)
#
# slampost::slampost is the umbrella target for users (every area).
include(GNUInstallDirs)

set(SLAMPOST_AREA_TARGETS "")
function(slampost_area name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPENDS;PUBLIC_LIBS;PRIVATE_LIBS;PRIVATE_SYSTEM_INCLUDES" ${ARGN})
  set(tgt slampost_${name})
  add_library(${tgt} STATIC ${A_SOURCES})
  add_library(slampost::${name} ALIAS ${tgt})
  set_target_properties(${tgt} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME slampost_${name}
                                          POSITION_INDEPENDENT_CODE ON)
  set(stage ${PROJECT_BINARY_DIR}/area-include/${name})
  file(MAKE_DIRECTORY ${stage}/slampost)
  if(NOT EXISTS ${stage}/slampost/${name})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/include/slampost/${name} ${stage}/slampost/${name} SYMBOLIC)
  endif()
  target_include_directories(${tgt} PUBLIC $<BUILD_INTERFACE:${stage}>
                                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  foreach(dep IN LISTS A_DEPENDS)
    target_link_libraries(${tgt} PUBLIC slampost_${dep})
  endforeach()
  target_link_libraries(${tgt} PUBLIC ${A_PUBLIC_LIBS} PRIVATE ${A_PRIVATE_LIBS})
  if(A_PRIVATE_SYSTEM_INCLUDES)
    target_include_directories(${tgt} SYSTEM PRIVATE ${A_PRIVATE_SYSTEM_INCLUDES})
  endif()
  slampost_warnings(${tgt})
  # The library never reads errno from <cmath>: let sqrt & co. compile to single instructions.
  target_compile_options(${tgt} PRIVATE -fno-math-errno)
  set(SLAMPOST_AREA_TARGETS ${SLAMPOST_AREA_TARGETS} ${tgt} PARENT_SCOPE)
endfunction()

slampost_area(core
  SOURCES core/camera.cpp core/error.cpp core/memory.cpp core/mesh_sampling.cpp core/parallel.cpp core/point_cloud.cpp core/random.cpp core/robot.cpp core/robot_estimate.cpp
          core/trajectory.cpp
  PUBLIC_LIBS Eigen3::Eigen PRIVATE_LIBS TBB::tbb)
slampost_area(io
  SOURCES io/file.cpp io/block_writer.cpp io/cloud_io.cpp io/ply.cpp io/pcd.cpp io/lzf_stream.cpp io/text.cpp io/trajectory_io.cpp io/sparse_model.cpp io/colmap.cpp io/stella.cpp
  DEPENDS core PRIVATE_LIBS liblzf::liblzf msgpackc-cxx)
slampost_area(search
  SOURCES search/kdtree.cpp search/batch_queries.cpp search/ray_origins.cpp search/spacing.cpp search/cell_grid.cpp search/mesh_distance.cpp
  DEPENDS core PRIVATE_SYSTEM_INCLUDES ${NANOFLANN_INCLUDE_DIR})
slampost_area(filters
  SOURCES filters/outlier.cpp filters/knn_mean.cpp filters/knn_kernels.cpp filters/vslam.cpp filters/visibility.cpp filters/labels.cpp
  DEPENDS search PRIVATE_SYSTEM_INCLUDES ${NANOFLANN_INCLUDE_DIR})
slampost_area(align SOURCES align/align.cpp DEPENDS core PUBLIC_LIBS nlohmann_json::nlohmann_json)
slampost_area(metrics SOURCES metrics/metrics.cpp metrics/projective.cpp metrics/projective_names.cpp DEPENDS search PUBLIC_LIBS nlohmann_json::nlohmann_json)
slampost_area(upsample
  SOURCES upsample/mls.cpp upsample/voxel_grid.cpp upsample/dilation_bound.cpp upsample/fit.cpp upsample/mls_names.cpp upsample/surface.cpp
          upsample/edge_trim.cpp upsample/refine.cpp upsample/density.cpp
  DEPENDS search PUBLIC_LIBS nlohmann_json::nlohmann_json)
# The surface upsampler's Poisson solver: Open3D's, in a plugin loaded on first use (Open3D's
# ~110 shared libraries cost every process ~70 ms to load, and only this stage needs them), or an
# error that says how to get it.
if(SLAMPOST_WITH_OPEN3D)
  add_library(slampost_poisson MODULE upsample/poisson_plugin.cpp)
  target_link_libraries(slampost_poisson PRIVATE Open3D::Open3D Eigen3::Eigen)
  set_target_properties(slampost_poisson PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib
                                                    CXX_VISIBILITY_PRESET hidden)
  slampost_warnings(slampost_poisson)
  target_sources(slampost_upsample PRIVATE upsample/poisson_dl.cpp)
  target_compile_definitions(slampost_upsample PRIVATE
    SLAMPOST_POISSON_BUILD_PATH="$<TARGET_FILE:slampost_poisson>"
    SLAMPOST_POISSON_INSTALL_PATH="${CMAKE_INSTALL_FULL_LIBDIR}/slampost/$<TARGET_FILE_NAME:slampost_poisson>"
    SLAMPOST_POISSON_LIBDIR="${CMAKE_INSTALL_LIBDIR}"
    SLAMPOST_BUILD_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(slampost_upsample PRIVATE ${CMAKE_DL_LIBS})
  add_dependencies(slampost_upsample slampost_poisson)
  install(TARGETS slampost_poisson LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/slampost)
else()
  target_sources(slampost_upsample PRIVATE upsample/poisson_none.cpp)
endif()
# The ray-cut surface mesh (issue 45): Qhull (libqhull_r, reentrant C) and Boost.Graph.
slampost_area(mesh
  SOURCES mesh/mesh.cpp mesh/delaunay.cpp mesh/rays.cpp mesh/cut.cpp mesh/extract.cpp
  DEPENDS search PRIVATE_LIBS Qhull::qhull_r PRIVATE_SYSTEM_INCLUDES ${BOOST_GRAPH_INCLUDE_DIR})
slampost_area(octomap
  SOURCES octomap/occupancy.cpp octomap/occupancy_io.cpp octomap/flown.cpp octomap/grid.cpp octomap/esdf.cpp
  DEPENDS io search PRIVATE_LIBS octomap PRIVATE_SYSTEM_INCLUDES ${OCTOMAP_INCLUDE_DIRS})
slampost_area(sim
  SOURCES sim/shapes.cpp sim/raycast.cpp sim/scene.cpp sim/simulator.cpp sim/paths.cpp
          sim/presets.cpp sim/sim_output.cpp sim/scan_scene.cpp sim/surface.cpp sim/reference.cpp
  DEPENDS io search PRIVATE_LIBS nlohmann_json::nlohmann_json)
# Headless renders (issue 18): stb_image_write and stb_easy_font from Debian's libstb-dev.
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb)
if(NOT STB_INCLUDE_DIR)
  message(FATAL_ERROR "stb_image_write.h not found: apt-get install libstb-dev")
endif()
slampost_area(render SOURCES render/render.cpp render/overlay.cpp DEPENDS io
  PRIVATE_SYSTEM_INCLUDES ${STB_INCLUDE_DIR})
# A planner's check of the maps (issue 17): OMPL's RRTConnect (Debian's libompl-dev).
find_package(ompl REQUIRED)
slampost_area(planning SOURCES planning/planner.cpp planning/truth.cpp DEPENDS octomap
  PRIVATE_LIBS ${OMPL_LIBRARIES} PRIVATE_SYSTEM_INCLUDES ${OMPL_INCLUDE_DIRS})
# One file per stage type (docs/DESIGN.md, "Adding a stage"): every file of pipeline/stages/.
file(GLOB slampost_stage_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/stages/*.cpp)
slampost_area(pipeline
  SOURCES pipeline/stage.cpp pipeline/stage_run.cpp ${slampost_stage_sources} pipeline/config.cpp pipeline/pipeline.cpp pipeline/summary.cpp pipeline/robot_setup.cpp pipeline/align_phase.cpp pipeline/planner_phase.cpp
  DEPENDS align filters io mesh metrics octomap planning render search sim upsample
  PUBLIC_LIBS nlohmann_json::nlohmann_json PRIVATE_LIBS yaml-cpp)
# The parameter sweep (docs/SWEEP.md): its YAML (with the pipeline's stage forms,
# src/pipeline/stage_detail.hpp), plan, runner, log, report and the distributed run.
slampost_area(sweep
  SOURCES sweep/primitives.cpp sweep/config.cpp sweep/plan.cpp sweep/runner.cpp sweep/log.cpp
          sweep/report.cpp sweep/distributed.cpp
  DEPENDS pipeline PRIVATE_LIBS yaml-cpp)
# Distributed sweeps over MPI (`mpirun -np N slampost sweep ...`): the only MPI code, and the
# only target that links MPI.
if(SLAMPOST_WITH_MPI)
  target_sources(slampost_sweep PRIVATE sweep/transport_mpi.cpp)
  target_link_libraries(slampost_sweep PRIVATE MPI::MPI_CXX)
  target_compile_definitions(slampost_sweep PRIVATE SLAMPOST_WITH_MPI=1)
endif()

# The HTML report (issue 18): three.js and Chart.js from Debian's libjs-three and libjs-chart.js,
# embedded into a generated source when slampost is configured (the page needs no file beside it).
find_file(SLAMPOST_THREE_JS three.min.js PATHS /usr/share/javascript/three NO_DEFAULT_PATH)
find_file(SLAMPOST_ORBIT_JS OrbitControls.js PATHS /usr/share/javascript/three/examples/js/controls
          NO_DEFAULT_PATH)
find_file(SLAMPOST_CHART_JS chart.min.js PATHS /usr/share/javascript/chart.js NO_DEFAULT_PATH)
if(NOT SLAMPOST_THREE_JS OR NOT SLAMPOST_ORBIT_JS OR NOT SLAMPOST_CHART_JS)
  message(FATAL_ERROR "three.js or Chart.js not found: apt-get install libjs-three libjs-chart.js")
endif()
set(_versions "")
foreach(pkg libjs-three libjs-chart.js)
  execute_process(COMMAND dpkg-query -W -f=${pkg}\ \${Version} ${pkg} OUTPUT_VARIABLE _v
                  ERROR_QUIET RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    set(_v "${pkg}")
  endif()
  list(APPEND _versions "${_v}")
endforeach()
list(JOIN _versions ", " _versions)
include(EmbedAssets)
slampost_embed_assets(OUTPUT ${PROJECT_BINARY_DIR}/generated/report_assets.cpp
  NAMESPACE slampost::report::detail VERSIONS "${_versions}"
  ASSETS three_js ${SLAMPOST_THREE_JS} orbit_controls_js ${SLAMPOST_ORBIT_JS} chart_js ${SLAMPOST_CHART_JS})
slampost_area(report
  SOURCES report/report.cpp report/from_dir.cpp report/page.cpp report/sweep.cpp report/process_folder.cpp
          ${PROJECT_BINARY_DIR}/generated/report_assets.cpp
  DEPENDS sweep render)
# The generated file is not ours to lint.
set_source_files_properties(${PROJECT_BINARY_DIR}/generated/report_assets.cpp PROPERTIES
  COMPILE_OPTIONS "-w")

# The umbrella target for users: every area.
add_library(slampost_all INTERFACE)
add_library(slampost::slampost ALIAS slampost_all)
set_target_properties(slampost_all PROPERTIES EXPORT_NAME slampost)
target_link_libraries(slampost_all INTERFACE ${SLAMPOST_AREA_TARGETS})
set(SLAMPOST_AREA_TARGETS ${SLAMPOST_AREA_TARGETS} PARENT_SCOPE)
