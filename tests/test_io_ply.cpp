#include <gtest/gtest.h>

#include <cstring>

#include "io_helpers.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "test_util.hpp"

using namespace slampost;
using test::expect_input_error;

TEST(Ply, RoundTripEveryEncoding) {
  const PointCloud c = test::rich_cloud(300);
  for (auto enc : {io::Encoding::Ascii, io::Encoding::Binary, io::Encoding::BinaryBigEndian}) {
    const std::string bytes = io::serialize(c, io::CloudFormat::Ply, enc);
    const io::MeshData d = io::parse_any(bytes, "mem.ply", io::CloudFormat::Auto);
    EXPECT_EQ(d.report.format, "ply");
    test::expect_same_cloud(c, d.mesh.vertices);
  }
}

TEST(Ply, MeshRoundTripAndFanTriangulation) {
  const std::string ascii =
      "ply\nformat ascii 1.0\ncomment a quad and a triangle\nelement vertex 5\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n4 0 1 2 3\n3 0 1 4\n";
  const io::MeshData d = io::parse_any(ascii, "quad.ply", io::CloudFormat::Auto);
  ASSERT_EQ(d.mesh.triangles.size(), 3u);
  EXPECT_EQ(d.mesh.triangles[1], (std::array<std::uint32_t, 3>{0, 2, 3}));
  for (auto enc : {io::Encoding::Binary, io::Encoding::BinaryBigEndian, io::Encoding::Ascii}) {
    const io::MeshData e = io::parse_any(io::serialize(d.mesh, io::CloudFormat::Ply, enc), "m.ply", io::CloudFormat::Auto);
    EXPECT_EQ(e.mesh.triangles, d.mesh.triangles);
    test::expect_same_cloud(d.mesh.vertices, e.mesh.vertices);
  }
}

TEST(Ply, ReadsDoublesOtherTypesAndExtraElements) {
  std::string h =
      "ply\r\nformat binary_little_endian 1.0\r\nelement camera 1\r\nproperty int id\r\nelement vertex 2\r\nproperty double x\r\n"
      "property double y\r\nproperty double z\r\nproperty ushort label\r\nproperty list uchar float junk\r\nend_header\r\n";
  auto put = [&](auto v) { h.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(std::int32_t{9});
  for (int i = 0; i < 2; ++i) {
    put(1.5 + i);
    put(-2.0);
    put(1e-3);
    put(std::uint16_t{65535});
    put(std::uint8_t{2});
    put(1.0f);
    put(2.0f);
  }
  const io::MeshData d = io::parse_ply(h, "t.ply");
  ASSERT_EQ(d.mesh.vertices.size(), 2u);
  EXPECT_EQ(d.mesh.vertices.positions[1], Eigen::Vector3f(2.5f, -2.0f, 1e-3f));
  ASSERT_NE(d.mesh.vertices.find_attribute("label"), nullptr);
  EXPECT_EQ(d.mesh.vertices.find_attribute("label")->values[0], 65535.0);
  EXPECT_EQ(d.mesh.vertices.find_attribute("label")->type, ScalarType::UInt16);
}

TEST(Ply, NonFiniteVerticesDroppedWithCount) {
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 2\n"
      "property list uchar uint vertex_indices\nend_header\n0 0 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 2 3\n3 0 1 2\n";
  const io::MeshData d = io::parse_any(ascii, "n.ply", io::CloudFormat::Auto);
  EXPECT_EQ(d.report.dropped_non_finite, 1u);
  EXPECT_EQ(d.mesh.vertices.size(), 3u);
  ASSERT_EQ(d.mesh.triangles.size(), 1u);
  EXPECT_EQ(d.mesh.triangles[0], (std::array<std::uint32_t, 3>{0, 1, 2}));
}

TEST(Ply, BadInputGivesLocatedErrors) {
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  expect_input_error([] { io::parse_ply("", "e.ply"); }, "^e\\.ply:1: expected the PLY magic");
  expect_input_error([] { io::parse_ply("\x7f\x45\x4c\x46garbage", "g.ply"); }, "g\\.ply:1: expected the PLY magic");
  expect_input_error([&] { io::parse_ply(head + "0 0 0\n1 1\n", "t.ply"); }, "t\\.ply:9: unexpected end of file");
  expect_input_error([&] { io::parse_ply(head + "0 0 0\n1 abc 1\n", "n.ply"); }, "n\\.ply:9: expected a number .*'abc'");
  expect_input_error([] { io::parse_ply("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n", "u.ply"); },
                     "u\\.ply:4: unknown property type 'float128'");
  expect_input_error([] { io::parse_ply("ply\nformat ascii 1.0\nelement vertex 99999999999999\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n", "a.ply"); },
                     "a\\.ply:3: element 'vertex' declares 99999999999999 records");
  expect_input_error([] { io::parse_ply("ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n123456789012345678901", "b.ply"); },
                     "b\\.ply: byte 12[0-9]: unexpected end of data|b\\.ply:3: element 'vertex' declares");
  expect_input_error([] { io::parse_ply("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "x.ply"); },
                     "x\\.ply:3: vertex element lacks");
  expect_input_error([] { io::parse_ply("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "h.ply"); }, "no 'end_header'");
  expect_input_error([] { io::parse_ply("ply\nformat xml 1.0\nend_header\n", "f.ply"); }, "f\\.ply:2: unknown PLY format 'xml'");
  expect_input_error([&] { io::parse_ply("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 2\n", "i.ply"); },
                     "i\\.ply:11: face references vertex 1");
}

TEST(Ply, BinaryListLengthBeyondData) {
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n";
  const float xyz[3] = {0, 0, 0};
  s.append(reinterpret_cast<const char*>(xyz), 12);
  const std::uint32_t n = 0xFFFFFFFFu;
  s.append(reinterpret_cast<const char*>(&n), 4);
  expect_input_error([&] { io::parse_ply(s, "l.ply"); }, "l\\.ply: byte [0-9]+: list 'vertex_indices' declares 4294967295 items");
}

TEST(Ply, FilesAreWrittenAtomicallyAndInputsProtected) {
  const auto dir = test::temp_dir();
  const PointCloud c = test::rich_cloud(10);
  const auto p = dir / "a.ply";
  io::write_cloud(p, c);
  const io::CloudData d = io::read_cloud(p);
  test::expect_same_cloud(c, d.cloud);
  for (const auto& e : std::filesystem::directory_iterator(dir)) EXPECT_EQ(e.path().filename(), "a.ply") << "temporary file left behind";
  io::WriteOptions wo;
  wo.inputs = {p};
  EXPECT_THROW(io::write_cloud(dir / "." / "a.ply", c, wo), ParameterError);
  EXPECT_THROW(io::write_cloud(dir / "a.unknown", c), ParameterError);
  expect_input_error([&] { io::read_cloud(dir / "missing.ply"); }, "missing\\.ply: cannot open");
  expect_input_error([&] { io::read_cloud(dir); }, "a folder, expected a COLMAP model");
}
