find_package(GTest REQUIRED)
include(GoogleTest)

set(SLAMPOST_TESTS test_core test_io_ply test_io_pcd test_io_text test_io_writers test_lzf_stream test_io_trajectory test_search
    test_filters test_edge_trim test_refine test_clearance test_visibility test_scan_scenes test_surface test_render test_report test_cli test_align test_metrics test_projective test_study_deviation test_upsample test_dilation_bound test_octomap test_grid test_planning test_sim test_sparse_model test_pipeline test_stage test_front_ends test_sweep test_hostile test_hostile2 test_hostile_readers test_output_guard test_robot_stack test_mesh test_mesh_stage test_density)
# One executable keeps link time low on 2 cores; tests are registered one by one for ctest.
list(TRANSFORM SLAMPOST_TESTS APPEND .cpp)
add_executable(slampost_tests ${SLAMPOST_TESTS})
target_link_libraries(slampost_tests PRIVATE slampost::slampost GTest::gtest_main nlohmann_json::nlohmann_json TBB::tbb yaml-cpp liblzf::liblzf)
target_include_directories(slampost_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# The OctoMap tests generate liboctomap's own test scan with liboctomap's float rotations.
target_include_directories(slampost_tests SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(slampost_tests PRIVATE ${OCTOMAP_LIBRARIES})
target_compile_definitions(slampost_tests PRIVATE
  SLAMPOST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SLAMPOST_CLI="$<TARGET_FILE:slampost>"
  SLAMPOST_ARTIFACTS_DIR="${CMAKE_CURRENT_BINARY_DIR}/artifacts")
add_dependencies(slampost_tests slampost)
if(SLAMPOST_WITH_OPEN3D)
  target_compile_definitions(slampost_tests PRIVATE SLAMPOST_EXPECT_OPEN3D)
endif()
slampost_warnings(slampost_tests)
slampost_precompile(slampost_tests <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Geometry>
  <algorithm> <cmath> <cstdint> <filesystem> <fstream> <functional> <random> <string> <vector>)
gtest_discover_tests(slampost_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

if(SLAMPOST_WITH_PCL)
  find_package(PCL 1.10 QUIET COMPONENTS common kdtree search filters surface)
endif()
if(PCL_FOUND)
  message(STATUS "PCL ${PCL_VERSION} found: PCL parity tests enabled")
  add_executable(slampost_pcl_parity test_pcl_parity.cpp test_pcl_parity_mls.cpp)
  target_link_libraries(slampost_pcl_parity PRIVATE slampost::slampost GTest::gtest_main ${PCL_LIBRARIES})
  target_include_directories(slampost_pcl_parity SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_include_directories(slampost_pcl_parity PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(slampost_pcl_parity PRIVATE SLAMPOST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(slampost_pcl_parity DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
else()
  message(STATUS "PCL not found: PCL parity tests are reported as skipped")
  add_test(NAME pcl_parity_skipped COMMAND ${CMAKE_COMMAND} -E echo "SKIPPED: PCL not installed (apt-get install libpcl-dev)")
  set_tests_properties(pcl_parity_skipped PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED")
endif()

# The docs name only what exists: every `slampost` command of README.md and docs/ against the CLI.
find_program(SLAMPOST_PYTHON3 python3 REQUIRED)
add_test(NAME docs_commands
  COMMAND ${SLAMPOST_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/docs_commands_test.py $<TARGET_FILE:slampost>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/docs_commands)
set_tests_properties(docs_commands PROPERTIES TIMEOUT 600)

# `slampost sweep` end to end: kill -9 + --resume, and (with MPI) 2 ranks vs 1 process.
add_test(NAME sweep_cli_resume
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_cli_test.sh resume $<TARGET_FILE:slampost>
          ${CMAKE_CURRENT_BINARY_DIR}/sweep_cli_resume)
set_tests_properties(sweep_cli_resume PROPERTIES TIMEOUT 600)
if(SLAMPOST_WITH_MPI)
  find_program(SLAMPOST_MPIRUN NAMES mpirun mpiexec HINTS ${MPI_HOME}/bin REQUIRED)
  add_test(NAME sweep_cli_mpi
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_cli_test.sh mpi $<TARGET_FILE:slampost>
            ${CMAKE_CURRENT_BINARY_DIR}/sweep_cli_mpi ${SLAMPOST_MPIRUN})
  set_tests_properties(sweep_cli_mpi PROPERTIES TIMEOUT 600)
endif()

# The installed package from a clean consumer project (find_package(slampost CONFIG)). Not in
# sanitizer builds: the consumer is built without the sanitizer runtime.
if(NOT SLAMPOST_SANITIZE)
  add_test(NAME install_consumer
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/install_consumer)
  set_tests_properties(install_consumer PROPERTIES TIMEOUT 600)
endif()

slampost_test_costs()
