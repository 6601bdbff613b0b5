# Build time on 2 cores (issue 50, docs/DESIGN.md "Tests and CI"). The heavy translation units are
# the ones that include the big header-only libraries, not the library's own sources:
#   apps/slampost/*.cpp  CLI11 (its validators are namespace-scope objects, so every TU that
#                        includes CLI/CLI.hpp compiles their constructors again: precompiled
#                        headers cannot help) -> unity batches of 8
#   tests/*.cpp          GoogleTest, nlohmann-json, Eigen -> precompiled headers
#   python/src/*.cpp     pybind11 (numpy, Eigen, STL casters), nlohmann-json -> precompiled headers
# Both keep the sources as they are (each one still builds alone with SLAMPOST_FAST_BUILD=OFF).
option(SLAMPOST_FAST_BUILD "Precompiled headers and unity batches for the heavy translation units" ON)

# Precompiled headers: third-party and standard headers only (the area layering of
# src/CMakeLists.txt stays checked by the sources' own includes).
function(slampost_precompile target)
  if(SLAMPOST_FAST_BUILD)
    target_precompile_headers(${target} PRIVATE ${ARGN})
  endif()
endfunction()

function(slampost_unity target batch)
  if(SLAMPOST_FAST_BUILD)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${batch})
  endif()
endfunction()

# ctest -j N starts the tests of highest COST first: each test's measured seconds
# (tests/costs.txt) so that the long ones do not start last and leave cores idle at the end.
# Call at the end of a directory's CMakeLists.txt. Tests added there with add_test() get it now;
# the ones gtest_discover_tests() adds at test time get it from a script that ctest includes
# after theirs (set_tests_properties() in ctest ignores names it does not know).
function(slampost_test_costs)
  file(STRINGS ${PROJECT_SOURCE_DIR}/tests/costs.txt lines REGEX "^[0-9]")
  set(script "")
  foreach(line IN LISTS lines)
    if(NOT line MATCHES "^([0-9.]+) +(.+)$")
      message(FATAL_ERROR "tests/costs.txt: expected 'SECONDS NAME', got '${line}'")
    endif()
    if(TEST "${CMAKE_MATCH_2}")
      set_tests_properties("${CMAKE_MATCH_2}" PROPERTIES COST ${CMAKE_MATCH_1})
    else()
      string(APPEND script "set_tests_properties([==[${CMAKE_MATCH_2}]==] PROPERTIES COST ${CMAKE_MATCH_1})\n")
    endif()
  endforeach()
  set(out ${CMAKE_CURRENT_BINARY_DIR}/test_costs.cmake)
  file(CONFIGURE OUTPUT ${out} CONTENT "${script}" @ONLY)
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${out})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/costs.txt)
endfunction()
