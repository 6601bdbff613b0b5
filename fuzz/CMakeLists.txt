# libFuzzer targets, one per reader. Configure with clang:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DSLAMPOST_BUILD_FUZZ=ON -DSLAMPOST_SANITIZE=ON
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SLAMPOST_BUILD_FUZZ needs clang (libFuzzer): CC=clang CXX=clang++")
endif()
# Coverage instrumentation for the library too.
target_compile_options(slampost_core PRIVATE -fsanitize=fuzzer-no-link)
set(readers ply pcd text off trajectory config)
set(id 1)
foreach(r IN LISTS readers)
  add_executable(fuzz_${r} fuzz_reader.cpp)
  target_compile_definitions(fuzz_${r} PRIVATE SLAMPOST_FUZZ_READER=${id})
  target_compile_options(fuzz_${r} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${r} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${r} PRIVATE slampost::core)
  slampost_warnings(fuzz_${r})
  math(EXPR id "${id} + 1")
endforeach()
