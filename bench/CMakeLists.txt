# Google Benchmark executables: kd-tree search and outlier filters, against reference libraries.
# PCL and Open3D are optional references: without them the benchmarks build and run slampost
# (and nanoflann) alone.
find_package(benchmark REQUIRED)

set(SLAMPOST_BENCHES bench_search bench_filters bench_upsample bench_io)

if(SLAMPOST_WITH_PCL)
  find_package(PCL 1.10 QUIET COMPONENTS common kdtree search filters surface io)
endif()
if(PCL_FOUND)
  message(STATUS "bench: PCL ${PCL_VERSION} found, PCL reference benchmarks enabled")
else()
  message(STATUS "bench: PCL not found (or SLAMPOST_WITH_PCL=OFF), PCL reference benchmarks disabled")
endif()

find_package(Open3D QUIET)
if(Open3D_FOUND)
  message(STATUS "bench: Open3D ${Open3D_VERSION} found, Open3D reference benchmarks enabled")
else()
  message(STATUS "bench: Open3D not found, Open3D reference benchmarks disabled")
endif()

foreach(b IN LISTS SLAMPOST_BENCHES)
  add_executable(${b} ${b}.cpp)
  target_link_libraries(${b} PRIVATE slampost::slampost benchmark::benchmark TBB::tbb)
  target_include_directories(${b} SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
  if(PCL_FOUND)
    # SYSTEM: PCL's (and its Boost/FLANN/VTK) headers must not fail the -Werror build.
    target_include_directories(${b} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    target_link_directories(${b} PRIVATE ${PCL_LIBRARY_DIRS})
    target_compile_definitions(${b} PRIVATE SLAMPOST_HAVE_PCL ${PCL_DEFINITIONS})
    target_link_libraries(${b} PRIVATE ${PCL_LIBRARIES})
  endif()
  if(Open3D_FOUND)
    # Imported targets' include directories are SYSTEM by default; say it explicitly anyway.
    get_target_property(_o3d_inc Open3D::Open3D INTERFACE_INCLUDE_DIRECTORIES)
    if(_o3d_inc)
      target_include_directories(${b} SYSTEM PRIVATE ${_o3d_inc})
    endif()
    target_compile_definitions(${b} PRIVATE SLAMPOST_HAVE_OPEN3D)
    target_link_libraries(${b} PRIVATE Open3D::Open3D)
  endif()
  target_compile_definitions(${b} PRIVATE SLAMPOST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  slampost_warnings(${b})
endforeach()

# Open3D's Poisson as a user runs it, the open3d anchor of scripts/quality-benchmark (a program, not
# a Google Benchmark: it writes the cloud that `slampost eval` scores).
if(Open3D_FOUND)
  add_executable(reference_poisson reference_poisson.cpp)
  target_link_libraries(reference_poisson PRIVATE slampost::slampost Open3D::Open3D)
  slampost_warnings(reference_poisson)
endif()

# The PCL programs that scripts/whole-process-benchmark times against the slampost CLI.
if(PCL_FOUND)
  add_executable(reference_pcl reference_pcl.cpp)
  target_include_directories(reference_pcl SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_directories(reference_pcl PRIVATE ${PCL_LIBRARY_DIRS})
  target_compile_definitions(reference_pcl PRIVATE ${PCL_DEFINITIONS})
  target_link_libraries(reference_pcl PRIVATE ${PCL_LIBRARIES})
  slampost_warnings(reference_pcl)
endif()

# The PCL parity tests (tests/test_pcl_parity*.cpp) on the whole real scans: ctest runs them on a
# tenth of the two large scans (tests/parity_util.hpp); this is the full-size case, run by hand
# (build/bench/pcl_parity_full, about a minute).
find_package(GTest QUIET)
if(PCL_FOUND AND GTest_FOUND)
  add_executable(pcl_parity_full ${PROJECT_SOURCE_DIR}/tests/test_pcl_parity.cpp
                                 ${PROJECT_SOURCE_DIR}/tests/test_pcl_parity_mls.cpp)
  target_link_libraries(pcl_parity_full PRIVATE slampost::slampost GTest::gtest_main ${PCL_LIBRARIES})
  target_include_directories(pcl_parity_full SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_include_directories(pcl_parity_full PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(pcl_parity_full PRIVATE SLAMPOST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                     SLAMPOST_PARITY_FULL_SCANS)
  slampost_warnings(pcl_parity_full)
endif()
