// Loads the Poisson plugin (poisson_plugin.cpp, libslampost_poisson.so) on first use, so that
// only a process that runs the surface upsampler pays for loading Open3D.
#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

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

/// The folders of the executable and of the shared object (the Python module) this code is
/// linked into. For the main program dladdr reports argv[0], which may be relative or a link:
/// /proc/self/exe is the program itself.
std::vector<fs::path> own_folders() {
  std::vector<fs::path> out;
  std::error_code ec;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_folders), &info) != 0 && info.dli_fname != nullptr &&
      info.dli_fname[0] != '\0') {
    const fs::path p = fs::weakly_canonical(fs::absolute(info.dli_fname, ec), ec);
    if (!ec) out.push_back(p.parent_path());
  }
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && (out.empty() || out.front() != exe.parent_path())) out.push_back(exe.parent_path());
  return out;
}

Plugin load() {
  Plugin p;
  const std::string name = fs::path(SLAMPOST_POISSON_BUILD_PATH).filename().string();
  std::vector<fs::path> candidates;
  if (const char* e = std::getenv("SLAMPOST_POISSON_PLUGIN"); e != nullptr && *e != '\0') {
    candidates.emplace_back(e);  // given explicitly: that one only
  } else {
    bool in_build_tree = false;
    for (const fs::path& here : own_folders()) {
      candidates.push_back(here / name);  // the installed Python package
      candidates.push_back(here.parent_path() / SLAMPOST_POISSON_LIBDIR / "slampost" /
                           name);  // PREFIX/bin/slampost
      in_build_tree = in_build_tree || here.string().starts_with(SLAMPOST_BUILD_DIR "/");
    }
    // A program of the build tree takes the build's plugin before an installed one.
    if (in_build_tree) candidates.emplace_back(SLAMPOST_POISSON_BUILD_PATH);
    candidates.emplace_back(SLAMPOST_POISSON_INSTALL_PATH);
    if (!in_build_tree) candidates.emplace_back(SLAMPOST_POISSON_BUILD_PATH);
  }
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
