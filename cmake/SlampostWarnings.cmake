# Warnings-as-errors on slampost's own targets only (never on dependencies).
# GCC 12's -Wmaybe-uninitialized gives false positives inside Eigen and nlohmann-json at -O3
# (GCC bugs 105562/107532 and relatives), so it is reported but not fatal.
function(slampost_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()
