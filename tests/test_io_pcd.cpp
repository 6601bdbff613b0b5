#include <gtest/gtest.h>

#include <cstring>

#include "io_helpers.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "test_util.hpp"

using namespace slampost;
using test::expect_input_error;

TEST(Pcd, RoundTripEveryEncoding) {
  const PointCloud c = test::rich_cloud(500);
  for (auto enc : {io::Encoding::Ascii, io::Encoding::Binary, io::Encoding::BinaryCompressed}) {
    const std::string bytes = io::serialize(c, io::CloudFormat::Pcd, enc);
    const io::MeshData d = io::parse_any(bytes, "mem.pcd", io::CloudFormat::Auto);
    EXPECT_EQ(d.report.format, "pcd");
    test::expect_same_cloud(c, d.mesh.vertices);
  }
}

TEST(Pcd, OrganizedCloudDropsNaNWithCount) {
  std::string s = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n"
                  "1 2 3\nnan nan nan\n4 5 6\n7 nan 9\n";
  const io::MeshData d = io::parse_any(s, "o.pcd", io::CloudFormat::Auto);
  EXPECT_EQ(d.report.points_in_file, 4u);
  EXPECT_EQ(d.report.dropped_non_finite, 2u);
  EXPECT_EQ(d.report.width, 2u);
  EXPECT_EQ(d.report.height, 2u);
  ASSERT_EQ(d.mesh.vertices.size(), 2u);
  EXPECT_EQ(d.mesh.vertices.positions[1], Eigen::Vector3f(4, 5, 6));
}

TEST(Pcd, CountGreaterThanOneIgnoredAndOldVersions) {
  // v0.6 without COUNT for one file, a 33-float FPFH-like field for another.
  const std::string v6 = "VERSION .6\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n";
  EXPECT_EQ(io::parse_pcd(v6, "v6.pcd").mesh.vertices.size(), 2u);
  std::string h = "FIELDS x y z hist label\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 3 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n";
  for (int i = 0; i < 2; ++i) {
    const float f[6] = {1.f + static_cast<float>(i), 2, 3, 9, 9, 9};
    h.append(reinterpret_cast<const char*>(f), sizeof f);
    const std::uint16_t l = static_cast<std::uint16_t>(40 + i);
    h.append(reinterpret_cast<const char*>(&l), 2);
  }
  const io::MeshData d = io::parse_pcd(h, "c.pcd");
  ASSERT_EQ(d.mesh.vertices.size(), 2u);
  EXPECT_EQ(d.mesh.vertices.positions[1].x(), 2.f);
  ASSERT_NE(d.mesh.vertices.find_attribute("label"), nullptr);
  EXPECT_EQ(d.mesh.vertices.find_attribute("label")->values[1], 41.0);
  EXPECT_EQ(d.mesh.vertices.find_attribute("hist"), nullptr);
  ASSERT_FALSE(d.report.notes.empty());
  EXPECT_NE(d.report.notes[0].find("hist"), std::string::npos);
}

TEST(Pcd, PayloadSettlesDisagreeingHeader) {
  // WIDTH*HEIGHT says 3, POINTS says 2; the binary payload holds 3 records.
  std::string h = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 2\nDATA binary\n";
  for (int i = 0; i < 3; ++i) {
    const float f[3] = {static_cast<float>(i), 0, 0};
    h.append(reinterpret_cast<const char*>(f), sizeof f);
  }
  const io::MeshData d = io::parse_pcd(h, "w.pcd");
  EXPECT_EQ(d.mesh.vertices.size(), 3u);
  ASSERT_FALSE(d.report.notes.empty());
  EXPECT_NE(d.report.notes[0].find("header disagrees"), std::string::npos);
  // Compressed: the uncompressed size decides.
  PointCloud c = test::random_cloud(5, 1);
  std::string comp = io::serialize(c, io::CloudFormat::Pcd, io::Encoding::BinaryCompressed);
  const auto pos = comp.find("POINTS 5");
  comp.replace(pos, 8, "POINTS 4");
  const io::MeshData e = io::parse_pcd(comp, "cw.pcd");
  EXPECT_EQ(e.mesh.vertices.size(), 5u);
  EXPECT_FALSE(e.report.notes.empty());
}

TEST(Pcd, BadInputGivesLocatedErrors) {
  const std::string h = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  expect_input_error([] { io::parse_pcd("", "e.pcd"); }, "e\\.pcd:0?: ?.*no DATA line|e\\.pcd.*no DATA");
  expect_input_error([&] { io::parse_pcd(h + "DATA ascii\n1 2 3\n", "t.pcd"); }, "t\\.pcd:[0-9]+: unexpected end of file: the header declares 2 points but only 1");
  expect_input_error([&] { io::parse_pcd(h + "DATA ascii\n1 2 3\n1 x 3\n", "n.pcd"); }, "n\\.pcd:10: expected a number for field 'y', found 'x'");
  expect_input_error([&] { io::parse_pcd(h + "DATA ascii\n1 2 3\n1 2\n", "c.pcd"); }, "c\\.pcd:10: expected 3 values per row, found 2");
  expect_input_error([&] { io::parse_pcd(h + "DATA binary\n0123456789", "b.pcd"); }, "b\\.pcd: byte [0-9]+: truncated binary data");
  expect_input_error([&] { io::parse_pcd(h + "DATA lzma\n", "k.pcd"); }, "k\\.pcd:8: unknown DATA kind 'lzma'");
  expect_input_error([] { io::parse_pcd("FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nDATA ascii\n", "s.pcd"); }, "s\\.pcd:2: SIZE entries must be 1, 2, 4 or 8, found '3'");
  expect_input_error([] { io::parse_pcd("FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 1\nDATA ascii\n1 2\n", "xy.pcd"); }, "xy\\.pcd:1: FIELDS lacks one of x, y, z");
  expect_input_error([] { io::parse_pcd("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 1\nBOGUS 1\nDATA ascii\n", "u.pcd"); }, "u\\.pcd:6: unknown PCD header key 'BOGUS'");
  // Absurd compressed sizes are refused before allocating.
  std::string z = h + "DATA binary_compressed\n";
  const std::uint32_t sizes[2] = {4, 0xFFFFFFF0u};
  z.append(reinterpret_cast<const char*>(sizes), 8);
  z += "abcd";
  expect_input_error([&] { io::parse_pcd(z, "z.pcd"); }, "z\\.pcd: byte [0-9]+: uncompressed size 4294967280 is impossible");
  // Corrupt LZF stream.
  std::string y = h + "DATA binary_compressed\n";
  const std::uint32_t s2[2] = {4, 24};
  y.append(reinterpret_cast<const char*>(s2), 8);
  y += "\xff\xff\xff\xff";
  expect_input_error([&] { io::parse_pcd(y, "y.pcd"); }, "y\\.pcd: byte [0-9]+: LZF decompression failed");
}

TEST(Pcd, RealScansLoadWithExpectedCounts) {
  SLAMPOST_REQUIRE_DATA("scans/office1.pcd");
  struct Case {
    const char* file;
    std::size_t points, in_file;
    const char* encoding;
  };
  for (const Case& c : {Case{"scans/bun0.pcd", 397, 397, "ascii"}, Case{"scans/milk.pcd", 13704, 13704, "binary_compressed"},
                        Case{"scans/office1.pcd", 254456, 307200, "binary_compressed"},
                        Case{"scans/table_scene_mug_stereo_textured.pcd", 209280, 307200, "binary_compressed"}}) {
    const io::CloudData d = io::read_cloud(test::data_file(c.file));
    EXPECT_EQ(d.cloud.size(), c.points) << c.file;
    EXPECT_EQ(d.report.points_in_file, c.in_file) << c.file;
    EXPECT_EQ(d.report.dropped_non_finite, c.in_file - c.points) << c.file;
    EXPECT_EQ(d.report.encoding, c.encoding) << c.file;
  }
  const io::CloudData bun = io::read_cloud(test::data_file("scans/bun0.pcd"));
  ASSERT_TRUE(bun.cloud.has_normals());
  EXPECT_NE(bun.cloud.find_attribute("curvature"), nullptr);
  EXPECT_NEAR(bun.cloud.positions[0].x(), 0.0054215998f, 1e-9f);
  const io::CloudData office = io::read_cloud(test::data_file("scans/office1.pcd"));
  EXPECT_TRUE(office.cloud.has_colors());
  EXPECT_EQ(office.report.width, 640u);
  EXPECT_EQ(office.report.height, 480u);
  // Re-encoding the real scan round-trips exactly.
  for (auto enc : {io::Encoding::Binary, io::Encoding::BinaryCompressed, io::Encoding::Ascii}) {
    const io::MeshData r = io::parse_any(io::serialize(office.cloud, io::CloudFormat::Pcd, enc), "re.pcd", io::CloudFormat::Auto);
    test::expect_same_cloud(office.cloud, r.mesh.vertices);
  }
}
