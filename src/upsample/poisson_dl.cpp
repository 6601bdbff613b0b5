// Loads the Poisson plugin (poisson_plugin.cpp, libslampost_poisson.so) on first use, so that
// only a process that runs the surface upsampler pays for loading Open3D.
#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>

#include "poisson.hpp"
#include "slampost/core/error.hpp"

namespace slampost::upsample::detail {
namespace {

namespace fs = std::filesystem;

using Entry = int (*)(const std::vector<Eigen::Vector3d>*, const Eigen::Vector3d*, std::size_t, int,
                      int, double, PoissonMesh*, std::string*) noexcept;

struct Plugin {
  Entry entry = nullptr;
  std::string tried;  ///< every candidate and why it was not used
};

/// The folder of the executable or shared object this code is linked into.
fs::path own_folder() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_folder), &info) != 0 && info.dli_fname != nullptr &&
      info.dli_fname[0] == '/')
    return fs::path(info.dli_fname).parent_path();
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

Plugin load() {
  Plugin p;
  const std::string name = fs::path(SLAMPOST_POISSON_BUILD_PATH).filename().string();
  std::vector<fs::path> candidates;
  if (const char* e = std::getenv("SLAMPOST_POISSON_PLUGIN"); e != nullptr && *e != '\0')
    candidates.emplace_back(e);
  const fs::path here = own_folder();
  if (!here.empty()) {
    candidates.push_back(here / name);                                     // the Python package
    candidates.push_back(here.parent_path() / "lib" / "slampost" / name);  // PREFIX/bin/slampost
  }
  candidates.emplace_back(SLAMPOST_POISSON_INSTALL_PATH);
  candidates.emplace_back(SLAMPOST_POISSON_BUILD_PATH);
  for (const fs::path& c : candidates) {
    std::error_code ec;
    if (!fs::is_regular_file(c, ec)) {
      p.tried += "\n  " + c.string() + " (not found)";
      continue;
    }
    void* h = ::dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (h == nullptr) {
      const char* why = ::dlerror();
      p.tried += "\n  " + c.string() + " (" + (why ? why : "dlopen failed") + ")";
      continue;
    }
    void* f = ::dlsym(h, "slampost_poisson_v1");
    if (f == nullptr) {
      p.tried += "\n  " + c.string() + " (no slampost_poisson_v1)";
      ::dlclose(h);
      continue;
    }
    p.entry = reinterpret_cast<Entry>(f);  // kept loaded for the life of the process
    return p;
  }
  return p;
}

const Plugin& plugin() {
  static const Plugin p = load();  // thread-safe initialisation
  return p;
}

}  // namespace

bool poisson_available() {
  return plugin().entry != nullptr;
}

PoissonMesh poisson(const std::vector<Eigen::Vector3d>& points,
                    std::span<const Eigen::Vector3d> viewpoints, int k, int depth, double scale) {
  const Plugin& p = plugin();
  if (p.entry == nullptr)
    throw ParameterError(
        "the surface upsampler needs Open3D's Poisson reconstruction, in slampost's plugin "
        "libslampost_poisson.so, which could not be loaded (set SLAMPOST_POISSON_PLUGIN to its "
        "path); tried:" +
        p.tried);
  PoissonMesh out;
  std::string error;
  if (p.entry(&points, viewpoints.data(), viewpoints.size(), k, depth, scale, &out, &error) != 0)
    throw Error("Open3D's Poisson reconstruction failed: " + error);
  return out;
}

}  // namespace slampost::upsample::detail
