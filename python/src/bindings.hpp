#pragma once
/// @file bindings.hpp
/// The parts of the Python module, one per binding file (module.cpp calls them in order).
#include <pybind11/pybind11.h>

namespace slampost::py {
void bind_core(pybind11::module_& m);      ///< Cloud, Trajectory, readers and writers
void bind_stages(pybind11::module_& m);    ///< the stage registry: filters and upsamplers
void bind_eval(pybind11::module_& m);      ///< align, evaluate, OctoMap
void bind_pipeline(pybind11::module_& m);  ///< simulate, process, sweep
}  // namespace slampost::py
