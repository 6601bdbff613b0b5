// Hostile inputs, round 2 (issue 48): the readers and writers, in memory. Each case names what
// main did with the input.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "io_helpers.hpp"
#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "test_util.hpp"

using namespace slampost;
using test::expect_input_error;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// An ASCII PLY of one vertex with x y z and one float property per name.
std::string wide_ply(const std::vector<std::string>& names) {
  std::string s =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\n";
  for (const std::string& n : names) s.append("property float ").append(n).append("\n");
  s += "end_header\n0 0 0";
  for (std::size_t i = 0; i < names.size(); ++i) s += " 1";
  return s + "\n";
}

/// "p0", "p1", ...: n distinct names.
std::vector<std::string> distinct_names(std::size_t n) {
  std::vector<std::string> v(n, "p");
  for (std::size_t i = 0; i < n; ++i) v[i].append(std::to_string(i));
  return v;
}

/// A model of `n` points seen by keyframe 0, with one PINHOLE camera.
io::SparseModel small_model(std::size_t n) {
  io::SparseModel m;
  for (std::size_t i = 0; i < n; ++i)
    m.points.positions.emplace_back(static_cast<float>(i), 1.0f, 5.0f);
  m.keyframes.push_back(1.0, Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity());
  m.keyframes.push_back(2.0, Eigen::Vector3d(1, 0, 0), Eigen::Quaterniond::Identity());
  return m;
}

}  // namespace

// A PLY header of 20,000 properties took over 60 s (names made unique by a linear search per
// try): now at most 4,096 per element, and unique names in linear time.
TEST(HostileReaders, WideHeadersAreBoundedAndLinear) {
  auto t0 = std::chrono::steady_clock::now();
  const std::string wide = wide_ply(distinct_names(5000));
  expect_input_error([&] { io::parse_ply(wide, "w.ply"); },
                     R"(w\.ply:\d+: element 'vertex' has more than 4096 properties)");
  EXPECT_LT(seconds_since(t0), 2.0);
  t0 = std::chrono::steady_clock::now();
  const io::MeshData d = io::parse_ply(wide_ply(std::vector<std::string>(4090, "a")), "d.ply");
  EXPECT_LT(seconds_since(t0), 3.0);
  ASSERT_EQ(d.mesh.vertices.attributes.size(), 4090u);
  EXPECT_EQ(d.mesh.vertices.attributes[2].name, "a__");
  EXPECT_EQ(d.mesh.vertices.attributes.back().name, "a" + std::string(4089, '_'));
  // The same bound and names in PCD and text clouds.
  std::string pcd = "FIELDS x y z";
  for (int i = 0; i < 5000; ++i) pcd += " f" + std::to_string(i);
  expect_input_error([&] { io::parse_pcd(pcd + "\nDATA ascii\n", "w.pcd"); },
                     R"(w\.pcd:1: 5003 FIELDS, more than 4096)");
  std::string text = "x y z";
  for (int i = 0; i < 4000; ++i) text += " a";
  text += "\n0 0 0";
  for (int i = 0; i < 4000; ++i) text += " 1";
  t0 = std::chrono::steady_clock::now();
  const io::MeshData t = io::parse_text_cloud(text + "\n", "d.xyz");
  EXPECT_LT(seconds_since(t0), 3.0);
  EXPECT_EQ(t.mesh.vertices.attributes.back().name, "a" + std::string(3999, '_'));
}

// uchar colours 300 / -5 / 1e9 were clamped to 255 0 255: a value outside its type is an error.
TEST(HostileReaders, IntegerValuesOutsideTheirTypeAreErrors) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty "
      "float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
      "0 0 0 1 2 3\n";
  expect_input_error(
      [&] { io::parse_ply(head + "1 1 1 300 0 0\n", "c.ply"); },
      R"(c\.ply:12: property 'red' of element 'vertex' is uint8 \(0 \.\. 255\), found 300)");
  expect_input_error([&] { io::parse_ply(head + "1 1 1 0 -5 0\n", "c.ply"); }, "found -5");
  expect_input_error([&] { io::parse_ply(head + "1 1 1 0 0 1e9\n", "c.ply"); }, "found 1000000000");
  expect_input_error(
      [&] {
        io::parse_pcd(
            "FIELDS x y z label\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 1\n"
            "POINTS 1\nDATA ascii\n0 0 0 256\n",
            "l.pcd");
      },
      R"(l\.pcd:8: field 'label' is uint8 \(0 \.\. 255\), found '256')");
  expect_input_error(
      [&] { io::parse_text_cloud("x y z red green blue\n0 0 0 1 2 300\n", "t.xyz"); },
      R"(t\.xyz:2: colour column 6 \('blue'\) is '300', expected 0 \.\. 255)");
}

// PCD: an overflowing WIDTH x HEIGHT said "neither POINTS nor WIDTH/HEIGHT"; no FIELDS, no line.
TEST(HostileReaders, PcdHeadersNameTheirLine) {
  expect_input_error(
      [] {
        io::parse_pcd(
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4294967296\nHEIGHT 4294967296\n"
            "DATA binary\n",
            "o.pcd");
      },
      R"(o\.pcd:5: WIDTH 4294967296 x HEIGHT 4294967296 points does not fit 64 bits)");
  expect_input_error(
      [] { io::parse_pcd("VERSION .7\nWIDTH 1\nPOINTS 1\nDATA ascii\n0 0 0\n", "n.pcd"); },
      R"(n\.pcd:4: no FIELDS line before DATA)");
}

// A UTF-8 byte order mark or a hex float on the first line: "the header must name exactly one
// x, y and z column".
TEST(HostileReaders, TextCloudFirstLines) {
  const io::MeshData d = io::parse_text_cloud(
      "\xEF\xBB\xBF"
      "0 0 0\n1 1 1\n",
      "bom.xyz");
  EXPECT_EQ(d.mesh.vertices.size(), 2u);
  expect_input_error([] { io::parse_text_cloud("0x1p3 0 0\n1 1 1\n", "hex.xyz"); },
                     R"(hex\.xyz:1: expected a decimal number in column 1, found '0x1p3')");
  // A header name may still start with a digit when the others do not.
  EXPECT_EQ(io::parse_text_cloud("x y z 1st\n0 0 0 4\n", "h.xyz").mesh.vertices.attributes[0].name,
            "1st");
}

// stella_vslam: NaN, 0 or negative intrinsics went on into COLMAP models; an unknown camera
// model was a usage error (exit 2); "keyframes" and "landmarks" given twice read as 0 points.
TEST(HostileReaders, StellaCamerasAndKeysAreChecked) {
  io::SparseModel m = small_model(3);
  m.points.add_attribute("first_keyframe", ScalarType::Int32);
  const std::string good = io::serialize_stella_msgpack(m);
  EXPECT_EQ(io::parse_stella_msgpack(good, "g.msg").points.size(), 3u);
  for (const double fx : {std::nan(""), 0.0, -500.0}) {
    io::SparseModel bad = m;
    bad.cameras.push_back({0, "cam", "Perspective", 640, 480, {fx, 500, 320, 240, 0, 0, 0, 0, 0}});
    bad.keyframe_camera.assign(2, 0);
    expect_input_error(
        [&] { io::parse_stella_msgpack(io::serialize_stella_msgpack(bad), "b.msg"); },
        R"(b\.msg: cameras\["cam"\]\.fx: expected a finite, positive number)");
  }
  // Two empty maps first, then the file's own keys: the keys come twice.
  ASSERT_EQ(static_cast<unsigned char>(good[0]) & 0xf0, 0x80);  // a fixmap
  std::string twice(1, static_cast<char>(good[0] + 2));
  for (const char* key : {"keyframes", "landmarks"})
    twice += static_cast<char>(0xa0 + 9) + std::string(key) + static_cast<char>(0x80);
  twice += good.substr(1);
  expect_input_error([&] { io::parse_stella_msgpack(twice, "t.msg"); },
                     R"re(t\.msg: the file: the key "(keyframes|landmarks)" is given twice)re");
}

// COLMAP: a zero focal length or a NaN parameter passed the reader.
TEST(HostileReaders, ColmapCamerasAreChecked) {
  const std::string imgs = "", pts = "";
  for (const char* cam :
       {"1 PINHOLE 640 480 0 500 320 240\n", "1 PINHOLE 640 480 500 500 nan 240\n",
        "1 SIMPLE_RADIAL 640 480 -1 320 240 0\n"})
    expect_input_error([&] { io::parse_colmap_text(cam, imgs, pts, "m"); },
                       R"(cameras\.txt:1: camera 1 \((PINHOLE|SIMPLE_RADIAL)\): parameter \d is)");
}

// A cloud with first_keyframe but no observer lists became a COLMAP model of empty tracks, which
// read back as 0 points; without either, the writer says why instead.
TEST(HostileReaders, ColmapTracksComeFromFirstKeyframe) {
  io::SparseModel m = small_model(4);
  Attribute& f = m.points.add_attribute("first_keyframe", ScalarType::Int32);
  f.values = {0, 1, 1, 0};
  const auto files = io::serialize_colmap(m, true);
  const io::SparseModel back = io::parse_colmap_binary(files[0], files[1], files[2], "m");
  ASSERT_EQ(back.points.size(), 4u);
  EXPECT_EQ(back.points.find_attribute("first_keyframe")->values, f.values);
  io::SparseModel none = small_model(4);
  EXPECT_THROW(io::serialize_colmap(none, true), ParameterError);
}

// A .msg whose top-level value is not a map fell through to the text reader's "no data rows".
TEST(HostileReaders, AMsgFileIsAStellaMapWhateverItHolds) {
  const auto dir = test::temp_dir();
  const auto p = dir / "array.msg";
  std::ofstream(p, std::ios::binary) << "\x93\x01\x02\x03";
  EXPECT_TRUE(io::is_sparse_model(p));
  expect_input_error([&] { io::read_map(p); },
                     R"(array\.msg: the file: expected a map, found an array of 3)");
}

// EuRoC stamps with a fraction of zeros are the integer exactly (a double loses nanoseconds).
TEST(HostileReaders, EurocZeroFractionsAreExactIntegers) {
  const std::string row = ",1,2,3,1,0,0,0\n";
  const io::TrajectoryData a =
      io::parse_trajectory("1403636580863555584" + row + "1403636580913555456" + row, "a.csv",
                           io::TrajectoryFormat::Auto);
  const io::TrajectoryData b =
      io::parse_trajectory("1403636580863555584.0000000000" + row + "1403636580913555456.0" + row,
                           "b.csv", io::TrajectoryFormat::Euroc);
  EXPECT_EQ(a.report.format, "euroc");
  EXPECT_EQ(a.trajectory.stamps, b.trajectory.stamps);
  EXPECT_EQ(a.trajectory.stamps[0],
            static_cast<double>(1403636580) + static_cast<double>(863555584) * 1e-9);
}

// Every pose of the estimate twice: 2N pairs without a word; the alignment pairs each stamp once.
// Finite coordinates of 1e30 gave an infinite diagonal (a float norm).
TEST(HostileReaders, DuplicatedPosesPairOnceAndLargeDiagonalsAreFinite) {
  // The ground truth at 50 Hz, the estimate at 10 Hz with each pose twice (40 < 100 poses: the
  // estimate is the shorter trajectory, whose stamps drive the association).
  Trajectory gt, est;
  const auto at = [](int i) {
    return Eigen::Vector3d(0.02 * i, 0.001 * i * i, 0.5 * std::sin(0.1 * i));
  };
  for (int i = 0; i < 100; ++i) gt.push_back(100 + 0.02 * i, at(i), Eigen::Quaterniond::Identity());
  for (int i = 0; i < 100; i += 5)
    for (int k = 0; k < 2; ++k)
      est.push_back(100 + 0.02 * i, 2.0 * at(i), Eigen::Quaterniond::Identity());
  const align::AlignResult r = align::align_trajectories(gt, est, {});
  EXPECT_EQ(r.association.size(), 20u);
  EXPECT_EQ(r.association.repeated_stamps, 20u);
  EXPECT_NE(r.association.note.find("repeat the stamp of another pose"), std::string::npos);
  EXPECT_NEAR(r.alignment.scale, 0.5, 1e-9);
  PointCloud c;
  c.positions = {{-1e30f, -1e30f, -1e30f}, {1e30f, 1e30f, 1e30f}};
  EXPECT_NEAR(bounding_box(c).diagonal(), 2e30 * std::sqrt(3.0), 1e24);
}
