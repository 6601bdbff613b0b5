// libFuzzer entry point for one reader, chosen at compile time by SLAMPOST_FUZZ_READER:
// 1 PLY, 2 PCD, 3 text cloud, 4 OFF, 5 trajectory (auto-detected, and as KITTI with a times file),
// 6 pipeline and sweep YAML configurations and camera files, 7 the sweep's resume log (rows.jsonl),
// 8 OctoMap .bt / .ot files (the header and tree checks in front of liboctomap's reader), 9 COLMAP
// sparse models (byte 0 't' text or else binary, bytes 1-4 the lengths of cameras and images as
// two little-endian uint16, then cameras, images, points3D), 10 stella_vslam msgpack map
// databases. Every
// input must either parse or throw slampost::Error; anything else (crash, hang, other exception,
// sanitizer report, out-of-memory) is a bug.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sweep/sweep.hpp"

#if SLAMPOST_FUZZ_READER == 8
#include <iostream>
// liboctomap reports every .ot it reads on std::cerr ("Reading octree type", "Done (N nodes)"):
// keep the fuzzer's log to the fuzzer's own lines.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::cerr.rdbuf(nullptr);
  return 0;
}
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
#if SLAMPOST_FUZZ_READER == 1
    (void)slampost::io::parse_any(bytes, "fuzz.ply", slampost::io::CloudFormat::Ply);
#elif SLAMPOST_FUZZ_READER == 2
    (void)slampost::io::parse_any(bytes, "fuzz.pcd", slampost::io::CloudFormat::Pcd);
#elif SLAMPOST_FUZZ_READER == 3
    (void)slampost::io::parse_any(bytes, "fuzz.xyz", slampost::io::CloudFormat::Text);
#elif SLAMPOST_FUZZ_READER == 4
    (void)slampost::io::parse_any(bytes, "fuzz.off", slampost::io::CloudFormat::Off);
#elif SLAMPOST_FUZZ_READER == 5
    (void)slampost::io::parse_trajectory(bytes, "fuzz.txt", slampost::io::TrajectoryFormat::Auto);
    // Also as KITTI with a times file made of the same bytes.
    (void)slampost::io::parse_trajectory(bytes, "fuzz.txt", slampost::io::TrajectoryFormat::Kitti,
                                         bytes, "times.txt");
#elif SLAMPOST_FUZZ_READER == 6
    try {
      (void)slampost::pipeline::parse_camera(bytes, "fuzz.yaml");
    } catch (const slampost::Error&) {
    }
    try {
      (void)slampost::pipeline::parse_config(bytes, "fuzz.yaml");
    } catch (const slampost::Error&) {
    }
    (void)slampost::pipeline::parse_sweep_config(bytes, "fuzz.yaml");
#elif SLAMPOST_FUZZ_READER == 7
    (void)slampost::pipeline::parse_row_log(bytes, "rows.jsonl", "");
#elif SLAMPOST_FUZZ_READER == 8
    (void)slampost::octo::OccupancyMap::parse(bytes, "fuzz.bt").stats();
#elif SLAMPOST_FUZZ_READER == 9
    if (size < 5) return 0;
    const std::size_t a = data[1] | (std::size_t{data[2]} << 8);
    const std::size_t b = data[3] | (std::size_t{data[4]} << 8);
    const std::string_view rest = bytes.substr(5);
    const std::string_view cams = rest.substr(0, a),
                           imgs = rest.substr(std::min(a, rest.size()), b),
                           pts = rest.substr(std::min(a + b, rest.size()));
    if (data[0] == 't')
      (void)slampost::io::parse_colmap_text(cams, imgs, pts, "fuzz");
    else
      (void)slampost::io::parse_colmap_binary(cams, imgs, pts, "fuzz");
#elif SLAMPOST_FUZZ_READER == 10
    (void)slampost::io::parse_stella_msgpack(bytes, "fuzz.msg");
#else
#error "SLAMPOST_FUZZ_READER must be 1..10 (see the comment above)"
#endif
  } catch (const slampost::Error&) {
    // A clear error is the expected outcome for bad input.
  }
  return 0;
}
