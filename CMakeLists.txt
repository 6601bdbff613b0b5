cmake_minimum_required(VERSION 3.25)
project(slampost VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SLAMPOST_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SLAMPOST_BUILD_BENCH "Build the Google Benchmark executables" ON)
option(SLAMPOST_BUILD_FUZZ "Build libFuzzer targets for every reader (needs clang)" OFF)
option(SLAMPOST_SANITIZE "Build everything with ASan + UBSan" OFF)
option(SLAMPOST_WITH_PCL "Use PCL as a reference in tests/benchmarks when it is installed" ON)
# The Python module (python/, docs/PYTHON.md): ON when Debian's pybind11-dev and python3-dev are
# there, OFF in sanitizer builds (an ASan-built extension needs the runtime preloaded).
# Debian's interpreter is the one it is built for (a pyenv or venv python3 earlier on PATH would
# lack python3-numpy): set Python_EXECUTABLE to choose another.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(_python_default OFF)
if(NOT SLAMPOST_SANITIZE)
  find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(pybind11_FOUND AND Python_FOUND AND NOT SLAMPOST_SANITIZE)
  set(_python_default ON)
endif()
option(SLAMPOST_BUILD_PYTHON "Build the Python module (needs pybind11-dev, python3-dev)" ${_python_default})

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(SlampostWarnings)
include(SlampostBuildSpeed)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(liblzf REQUIRED)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(octomap 1.9 REQUIRED)
find_package(yaml-cpp REQUIRED)
# stella_vslam map databases (Debian's libmsgpack-cxx-dev, header-only msgpack-c for C++).
find_package(msgpack 4 CONFIG REQUIRED)
# The ray-cut mesh (issue 45): Qhull's reentrant Delaunay (libqhull-dev) and Boost.Graph's
# Boykov-Kolmogorov max-flow (libboost-graph-dev, header-only).
find_package(Qhull CONFIG REQUIRED)
find_path(BOOST_GRAPH_INCLUDE_DIR boost/graph/boykov_kolmogorov_max_flow.hpp)
if(NOT BOOST_GRAPH_INCLUDE_DIR)
  message(FATAL_ERROR "Boost.Graph not found: apt-get install libboost-graph-dev")
endif()
# MPI for distributed sweeps (`mpirun -np N slampost sweep ...`): optional, ON when found. Off by
# default in sanitizer builds (LeakSanitizer reports OpenMPI's own allocations at exit).
find_package(MPI COMPONENTS CXX QUIET)
set(_mpi_default OFF)
if(MPI_CXX_FOUND AND NOT SLAMPOST_SANITIZE)
  set(_mpi_default ON)
endif()
option(SLAMPOST_WITH_MPI "Build slampost sweep with MPI (needs libopenmpi-dev)" ${_mpi_default})
if(SLAMPOST_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "SLAMPOST_WITH_MPI=ON but MPI (C++) was not found: apt-get install libopenmpi-dev openmpi-bin")
endif()
message(STATUS "slampost sweep with MPI: ${SLAMPOST_WITH_MPI}")

# Open3D for the surface upsampler's Poisson reconstruction (issue 16): optional, ON when found.
find_package(Open3D QUIET)
set(_open3d_default OFF)
if(Open3D_FOUND)
  set(_open3d_default ON)
endif()
option(SLAMPOST_WITH_OPEN3D "Build the surface upsampler with Open3D's Poisson (needs libopen3d-dev)" ${_open3d_default})
if(SLAMPOST_WITH_OPEN3D AND NOT Open3D_FOUND)
  message(FATAL_ERROR "SLAMPOST_WITH_OPEN3D=ON but Open3D was not found: apt-get install libopen3d-dev")
endif()
message(STATUS "slampost surface upsampler with Open3D: ${SLAMPOST_WITH_OPEN3D}")

if(SLAMPOST_SANITIZE)
  # -g1: line tables only, enough for the sanitizers' stack traces (a third faster to compile
  # than the -g of RelWithDebInfo).
  # The ignorelist keeps UBSan out of Eigen's headers (cmake/sanitize-ignorelist.txt says why).
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -g1 -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/cmake/sanitize-ignorelist.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(src)
add_subdirectory(apps/slampost)

# Installation: headers, the area libraries, the CLI and a CMake package, so that another project
# does find_package(slampost CONFIG) and links slampost::slampost (or one area, slampost::io, ...).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(SLAMPOST_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/slampost)
install(TARGETS ${SLAMPOST_AREA_TARGETS} slampost_all EXPORT slampostTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/slampost DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS slampost RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT slampostTargets NAMESPACE slampost:: DESTINATION ${SLAMPOST_CMAKE_DIR})
configure_package_config_file(cmake/slampostConfig.cmake.in
  ${PROJECT_BINARY_DIR}/slampostConfig.cmake INSTALL_DESTINATION ${SLAMPOST_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/slampostConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/slampostConfig.cmake ${PROJECT_BINARY_DIR}/slampostConfigVersion.cmake
        DESTINATION ${SLAMPOST_CMAKE_DIR})
install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/doc/slampost)
# Qhull's licence asks that its notice travel with a program that includes Qhull (DESIGN.md,
# the licences): Debian's copyright file of libqhull_r, installed beside slampost's own.
file(GLOB SLAMPOST_QHULL_NOTICE /usr/share/doc/libqhull-r*/copyright)
if(SLAMPOST_QHULL_NOTICE)
  list(GET SLAMPOST_QHULL_NOTICE 0 SLAMPOST_QHULL_NOTICE)
  install(FILES ${SLAMPOST_QHULL_NOTICE} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/doc/slampost
          RENAME qhull-copyright.txt)
else()
  message(WARNING "Qhull's copyright file (/usr/share/doc/libqhull-r*/copyright) not found: "
                  "an installed slampost will lack Qhull's notice")
endif()

if(SLAMPOST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SLAMPOST_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(SLAMPOST_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SLAMPOST_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
