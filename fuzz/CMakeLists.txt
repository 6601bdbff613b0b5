# libFuzzer targets, one per reader, in the sanitizer build beside the tests (scripts/test):
#   cmake --preset sanitize && cmake --build build-san   (clang, -DSLAMPOST_BUILD_FUZZ=ON -DSLAMPOST_SANITIZE=ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SLAMPOST_BUILD_FUZZ needs clang (libFuzzer): CC=clang CXX=clang++")
endif()
# Coverage instrumentation (-fsanitize=fuzzer-no-link: edge counters, comparison tracing) for the
# areas the readers live in, which is where the fuzzers find their way: of the functions the
# corpora reach, all but 4 (name parsers in search, sim, metrics, align) are in core, io, octomap,
# pipeline and sweep. The other areas (kd-tree, filters, simulator, upsampling, ...) are what the
# sanitized tests of the same build spend their time in, and a callback on every comparison would
# only slow those down. The tests link with ASan + UBSan alone: ASan's runtime has the (empty)
# coverage callbacks.
set(SLAMPOST_FUZZ_COVERAGE_AREAS core io octomap pipeline sweep CACHE STRING
    "Areas compiled with -fsanitize=fuzzer-no-link in a fuzz build")
foreach(area IN LISTS SLAMPOST_FUZZ_COVERAGE_AREAS)
  target_compile_options(slampost_${area} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()
set(readers ply pcd text off trajectory config log octree colmap stella)
set(id 1)
foreach(r IN LISTS readers)
  add_executable(fuzz_${r} fuzz_reader.cpp)
  target_compile_definitions(fuzz_${r} PRIVATE SLAMPOST_FUZZ_READER=${id})
  target_compile_options(fuzz_${r} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${r} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${r} PRIVATE slampost::slampost)
  slampost_warnings(fuzz_${r})
  math(EXPR id "${id} + 1")
endforeach()
