# The Python module `slampost` (docs/PYTHON.md): pybind11 (Debian's pybind11-dev) over the C++
# library, for Debian's python3. The package folder build/python/slampost holds the extension
# (_core) and the pure-Python part; `cmake --install build --component python` copies it into
# SLAMPOST_PYTHON_INSTALL_DIR, so `python3 -c "import slampost"` works without a PYTHONPATH.
find_package(Python 3 COMPONENTS Interpreter Development.Module REQUIRED)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG REQUIRED)

pybind11_add_module(slampost_python MODULE NO_EXTRAS
  src/module.cpp src/convert.cpp src/bind_core.cpp src/bind_stages.cpp src/bind_eval.cpp
  src/bind_pipeline.cpp)
target_link_libraries(slampost_python PRIVATE slampost::slampost nlohmann_json::nlohmann_json)
target_compile_definitions(slampost_python PRIVATE SLAMPOST_VERSION="${PROJECT_VERSION}")
set(pkg ${CMAKE_CURRENT_BINARY_DIR}/slampost)
set_target_properties(slampost_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${pkg})
slampost_warnings(slampost_python)
slampost_precompile(slampost_python <pybind11/pybind11.h> <pybind11/eigen.h> <pybind11/numpy.h>
  <pybind11/stl.h> <pybind11/stl/filesystem.h> <nlohmann/json.hpp>)

# The pure-Python files beside the extension, copied at build time (edits rebuild them).
set(py_files __init__.py esdf.py py.typed)
set(py_out "")
foreach(f IN LISTS py_files)
  add_custom_command(OUTPUT ${pkg}/${f} COMMAND ${CMAKE_COMMAND} -E copy_if_different
                     ${CMAKE_CURRENT_SOURCE_DIR}/slampost/${f} ${pkg}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/slampost/${f})
  list(APPEND py_out ${pkg}/${f})
endforeach()
add_custom_target(slampost_python_files ALL DEPENDS ${py_out})
add_dependencies(slampost_python slampost_python_files)

# Relative to CMAKE_INSTALL_PREFIX: with the default prefix /usr/local this is Debian's
# /usr/local/lib/python3.X/dist-packages, which Debian's python3 has on its path; an install into
# another prefix (tests/consumer_test.sh) stays inside it.
set(SLAMPOST_PYTHON_INSTALL_DIR lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages
    CACHE STRING "Where `cmake --install` puts the Python package (relative: under the prefix)")
if(IS_ABSOLUTE "${SLAMPOST_PYTHON_INSTALL_DIR}")
  message(WARNING "SLAMPOST_PYTHON_INSTALL_DIR is absolute (${SLAMPOST_PYTHON_INSTALL_DIR}): "
                  "`cmake --install --prefix P` will not move it under P")
endif()
message(STATUS "slampost Python module for ${Python_EXECUTABLE}, installs into "
               "${CMAKE_INSTALL_PREFIX}/${SLAMPOST_PYTHON_INSTALL_DIR}")
install(TARGETS slampost_python LIBRARY DESTINATION ${SLAMPOST_PYTHON_INSTALL_DIR}/slampost COMPONENT python)
# The surface upsampler's Open3D plugin, beside the module that loads it on first use.
if(TARGET slampost_poisson)
  install(TARGETS slampost_poisson LIBRARY DESTINATION ${SLAMPOST_PYTHON_INSTALL_DIR}/slampost COMPONENT python)
endif()
install(FILES ${py_out} DESTINATION ${SLAMPOST_PYTHON_INSTALL_DIR}/slampost COMPONENT python)

if(SLAMPOST_BUILD_TESTS)
  # pytest (Debian's python3-pytest); RUN_SERIAL: the GIL test times two threads on 2 cores.
  add_test(NAME python.pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python.pytest PROPERTIES
    ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};SLAMPOST_CLI=$<TARGET_FILE:slampost>;SLAMPOST_SOURCE=${PROJECT_SOURCE_DIR}"
    TIMEOUT 900 RUN_SERIAL TRUE)
  add_test(NAME python.example
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/examples/filter_align_evaluate.py
                   --out ${CMAKE_CURRENT_BINARY_DIR}/example-out)
  set_tests_properties(python.example PROPERTIES
    ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};SLAMPOST_SOURCE=${PROJECT_SOURCE_DIR}" TIMEOUT 300)
  slampost_test_costs()
endif()
