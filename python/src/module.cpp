// The Python module slampost._core (docs/PYTHON.md): exceptions, then the binding files.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "slampost/core/error.hpp"

PYBIND11_MODULE(_core, m) {
  namespace pyb = pybind11;
  m.doc() = "slampost's C++ library (use the package: import slampost)";
  // Library errors keep their messages; both are ValueErrors, as bad values are.
  static pyb::exception<slampost::Error> error(m, "Error", PyExc_ValueError);
  static pyb::exception<slampost::InputError> input_error(m, "InputError", error.ptr());
  static pyb::exception<slampost::ParameterError> parameter_error(m, "ParameterError", error.ptr());
  // A computation that would need more memory than the machine has (its message says how much).
  static pyb::exception<slampost::OutOfMemory> out_of_memory(m, "OutOfMemory", PyExc_MemoryError);
  pyb::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const slampost::InputError& e) {
      input_error(e.what());
    } catch (const slampost::ParameterError& e) {
      parameter_error(e.what());
    } catch (const slampost::OutOfMemory& e) {
      out_of_memory(e.what());
    } catch (const slampost::Error& e) {
      error(e.what());
    }
  });
  m.attr("__version__") = SLAMPOST_VERSION;
  slampost::py::bind_core(m);
  slampost::py::bind_stages(m);
  slampost::py::bind_eval(m);
  slampost::py::bind_pipeline(m);
}
