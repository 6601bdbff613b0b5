#include <gtest/gtest.h>

#include "io_helpers.hpp"
#include "slampost/io/cloud_io.hpp"
#include "test_util.hpp"

using namespace slampost;
using test::expect_input_error;

TEST(TextCloud, Variants) {
  auto read = [](const std::string& s) { return io::parse_any(s, "t.xyz", io::CloudFormat::Text); };
  EXPECT_EQ(read("1 2 3\n4 5 6\n").mesh.vertices.size(), 2u);
  EXPECT_EQ(read("1, 2, 3\n4,5,6\n").mesh.vertices.positions[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(read("1;2;3\r\n4;5;6\r\n").mesh.vertices.size(), 2u);
  const io::MeshData n = read("0 0 0 0 0 1\n1 0 0 0 1 0\n");
  ASSERT_TRUE(n.mesh.vertices.has_normals());
  EXPECT_EQ(n.mesh.vertices.normals[1], Eigen::Vector3f(0, 1, 0));
  // Header line with names.
  const io::MeshData h = read("x,y,z,intensity\n1,2,3,0.5\n");
  ASSERT_NE(h.mesh.vertices.find_attribute("intensity"), nullptr);
  EXPECT_EQ(h.mesh.vertices.find_attribute("intensity")->values[0], 0.5);
  // Leading index column, as ORB-SLAM exporters write it.
  const io::MeshData id = read("# id x y z\n17 1 2 3\n18 4 5 6\n");
  EXPECT_EQ(id.mesh.vertices.positions[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(id.mesh.vertices.find_attribute("id")->values[1], 18.0);
  const io::MeshData id2 = read("17 1 2 3\n18 4 5 6\n");
  EXPECT_EQ(id2.mesh.vertices.positions[1], Eigen::Vector3f(4, 5, 6));
  // Blank lines, comments and leading spaces.
  EXPECT_EQ(read("\n  # comment\n -1 2 3\n\n 4 5 6  \n").mesh.vertices.size(), 2u);
  // Non-finite rows are dropped and counted.
  EXPECT_EQ(read("1 2 3\nnan 1 1\n").report.dropped_non_finite, 1u);
}

TEST(TextCloud, RoundTripKeepsAttributeValues) {
  const PointCloud c = test::rich_cloud(100);
  const io::MeshData d = io::parse_any(io::serialize(c, io::CloudFormat::Text, io::Encoding::Ascii), "r.xyz", io::CloudFormat::Auto);
  test::expect_same_cloud(c, d.mesh.vertices, /*types_kept=*/false);
}

TEST(TextCloud, BadInput) {
  expect_input_error([] { io::parse_text_cloud("", "e.xyz"); }, "^e\\.xyz: empty file");
  expect_input_error([] { io::parse_text_cloud("1 2 3\n4 5\n", "c.xyz"); }, "^c\\.xyz:2: expected 3 values \\(as on line 1\\), found 2");
  expect_input_error([] { io::parse_text_cloud("1 2 3\n4 5 z\n", "n.xyz"); }, "^n\\.xyz:2: expected a number in column 3, found 'z'");
  expect_input_error([] { io::parse_text_cloud("1 2\n", "s.xyz"); }, "^s\\.xyz:1: expected at least 3 columns");
  expect_input_error([] { io::parse_text_cloud(std::string("\x01\x02\xff\xfe", 4), "g.xyz"); }, "^g\\.xyz:1?:? ?(no data rows|expected)");
}

TEST(TextCloud, RealOrbSlamMapPoints) {
  SLAMPOST_REQUIRE_DATA("euroc_v101_orbslam2_stereo/MapPoints.txt");
  const io::CloudData d = io::read_cloud(test::data_file("euroc_v101_orbslam2_stereo/MapPoints.txt"));
  EXPECT_EQ(d.cloud.size(), 6300u);
  EXPECT_EQ(d.report.format, "text");
  EXPECT_NEAR(d.cloud.positions[0].x(), -0.8499028f, 1e-7f);
}

TEST(Off, ReadWriteAndVariants) {
  const std::string s = "OFF\n# a comment\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 1 2 255 0 0\n";
  const io::MeshData d = io::parse_any(s, "m.off", io::CloudFormat::Auto);
  EXPECT_EQ(d.report.format, "off");
  EXPECT_EQ(d.mesh.vertices.size(), 4u);
  EXPECT_EQ(d.mesh.triangles.size(), 3u);
  const io::MeshData r = io::parse_off(io::serialize(d.mesh, io::CloudFormat::Off, io::Encoding::Ascii), "r.off");
  EXPECT_EQ(r.mesh.triangles, d.mesh.triangles);
  test::expect_same_cloud(d.mesh.vertices, r.mesh.vertices);
  const io::MeshData c = io::parse_off("COFF\n1 0 0\n1 2 3 255 128 0 255\n", "c.off");
  ASSERT_TRUE(c.mesh.vertices.has_colors());
  EXPECT_EQ(c.mesh.vertices.colors[0][1], 128);
}

TEST(Off, BadInput) {
  expect_input_error([] { io::parse_off("", "e.off"); }, "^e\\.off:1: empty file");
  expect_input_error([] { io::parse_off("PLY\n", "k.off"); }, "^k\\.off:1: expected the OFF keyword");
  expect_input_error([] { io::parse_off("OFF\n1000000 0 0\n1 2 3\n", "a.off"); }, "^a\\.off:[0-9]+: counts 1000000 vertices");
  expect_input_error([] { io::parse_off("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "i.off"); }, "^i\\.off:6: face references vertex 7");
  expect_input_error([] { io::parse_off("OFF\n1 0 0\n0 x 0\n", "n.off"); }, "^n\\.off:3: expected a number");
}

TEST(Off, RgbaWithoutFacesAndUnitColours) {
  const io::MeshData d = io::parse_off("COFF\n2 0 0\n0 0 0 255 0 0 255\n1 1 1 0 255 0 255\n", "rgba.off");
  ASSERT_EQ(d.mesh.vertices.size(), 2u);
  EXPECT_EQ(d.mesh.vertices.positions[1], Eigen::Vector3f(1, 1, 1));
  EXPECT_EQ(d.mesh.vertices.colors[1][1], 255);
  const io::MeshData u = io::parse_off("COFF\n1 0 0\n0 0 0 1.0 0.5 0.0\n", "unit.off");
  EXPECT_EQ(u.mesh.vertices.colors[0][0], 255);
  EXPECT_EQ(u.mesh.vertices.colors[0][1], 128);
}

TEST(TextCloud, OutOfRangeTokenWithGarbageIsAnError) {
  expect_input_error([] { io::parse_text_cloud("1 2 3\n1e999abc 2 3\n", "g.xyz"); }, "^g\\.xyz:2: expected a number in column 1");
}
