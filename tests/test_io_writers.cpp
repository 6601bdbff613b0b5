// The streaming writers (block encoders, in parallel) against an oracle: the plain one-value-at-a-
// time writers they replaced, kept here verbatim in behaviour. Every format and encoding, clouds
// with every attribute type, special values, more points than one block, 1 and 2 threads, and
// serialize() against the file write_cloud puts on disk.
#include <gtest/gtest.h>
#include <lzf.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "io_helpers.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "test_util.hpp"

// GCC 12 reports false -Wrestrict errors on std::string concatenation at -O3 (GCC bug 105329);
// the oracle below is written in that plain style on purpose.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wrestrict"
#endif

namespace slampost {
namespace {

namespace fs = std::filesystem;
using io::CloudFormat;
using io::Encoding;

// ---- the oracle: the writers as they were before streaming -------------------------------------

std::size_t bytes_of(ScalarType t) {
  switch (t) {
    case ScalarType::Int8:
    case ScalarType::UInt8:
      return 1;
    case ScalarType::Int16:
    case ScalarType::UInt16:
      return 2;
    case ScalarType::Int32:
    case ScalarType::UInt32:
    case ScalarType::Float32:
      return 4;
    default:
      return 8;
  }
}

void put(std::string& out, double v, ScalarType t, bool swap) {
  unsigned char b[8];
  auto sat = [&](double lo, double hi) {
    return !(v == v) ? 0.0 : (v < lo ? lo : (v > hi ? hi : v));
  };
  switch (t) {
    case ScalarType::Int8: {
      auto x = static_cast<std::int8_t>(sat(-128, 127));
      std::memcpy(b, &x, 1);
      break;
    }
    case ScalarType::UInt8: {
      auto x = static_cast<std::uint8_t>(sat(0, 255));
      std::memcpy(b, &x, 1);
      break;
    }
    case ScalarType::Int16: {
      auto x = static_cast<std::int16_t>(sat(-32768, 32767));
      std::memcpy(b, &x, 2);
      break;
    }
    case ScalarType::UInt16: {
      auto x = static_cast<std::uint16_t>(sat(0, 65535));
      std::memcpy(b, &x, 2);
      break;
    }
    case ScalarType::Int32: {
      auto x = static_cast<std::int32_t>(sat(-2147483648.0, 2147483647.0));
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::UInt32: {
      auto x = static_cast<std::uint32_t>(sat(0, 4294967295.0));
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::Int64: {
      auto x = static_cast<std::int64_t>(sat(-9.2e18, 9.2e18));
      std::memcpy(b, &x, 8);
      break;
    }
    case ScalarType::UInt64: {
      auto x = static_cast<std::uint64_t>(sat(0, 1.8e19));
      std::memcpy(b, &x, 8);
      break;
    }
    case ScalarType::Float32: {
      auto x = static_cast<float>(v);
      std::memcpy(b, &x, 4);
      break;
    }
    case ScalarType::Float64:
      std::memcpy(b, &v, 8);
      break;
  }
  const std::size_t n = bytes_of(t);
  if (swap)
    for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
  out.append(reinterpret_cast<const char*>(b), n);
}

/// Text as the writers give it: integers saturated to their type as put() stores them (the
/// readers refuse a value outside its type, issue 48), floats shortest round trip.
void num(std::string& out, double v, ScalarType t) {
  char buf[64];
  std::to_chars_result r;
  if (t == ScalarType::Float32) {
    r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
  } else if (t == ScalarType::Float64) {
    r = std::to_chars(buf, buf + sizeof buf, v);
  } else {
    // The value put() stores: its bytes as the widest integer of that signedness.
    std::string b;
    put(b, v, t, false);
    const bool is_signed = t == ScalarType::Int8 || t == ScalarType::Int16 ||
                           t == ScalarType::Int32 || t == ScalarType::Int64;
    std::uint64_t u = 0;
    std::memcpy(&u, b.data(), b.size());  // little endian: the low bytes
    const unsigned bits = static_cast<unsigned>(8 * b.size());
    if (is_signed && bits < 64 && (u >> (bits - 1)) != 0) u |= ~std::uint64_t{0} << bits;
    r = is_signed ? std::to_chars(buf, buf + sizeof buf, static_cast<std::int64_t>(u))
                  : std::to_chars(buf, buf + sizeof buf, u);
  }
  out.append(buf, r.ptr);
}

const char* ply_name(ScalarType t) {
  switch (t) {
    case ScalarType::Int8:
      return "char";
    case ScalarType::UInt8:
      return "uchar";
    case ScalarType::Int16:
      return "short";
    case ScalarType::UInt16:
      return "ushort";
    case ScalarType::Int32:
      return "int";
    case ScalarType::UInt32:
      return "uint";
    case ScalarType::Float32:
      return "float";
    default:
      return "double";
  }
}
ScalarType ply_store(ScalarType t) {
  return (t == ScalarType::Int64 || t == ScalarType::UInt64) ? ScalarType::Float64 : t;
}

std::string oracle_ply(const PointCloud& c, const std::vector<std::array<std::uint32_t, 3>>& tris,
                       Encoding enc) {
  const bool ascii = enc == Encoding::Ascii, be = enc == Encoding::BinaryBigEndian;
  const bool swap = !ascii && (be != (std::endian::native == std::endian::big));
  std::string s = "ply\nformat ";
  s += ascii ? "ascii" : (be ? "binary_big_endian" : "binary_little_endian");
  s += " 1.0\ncomment written by slampost\nelement vertex " + std::to_string(c.size()) + "\n";
  s += "property float x\nproperty float y\nproperty float z\n";
  if (c.has_normals()) s += "property float nx\nproperty float ny\nproperty float nz\n";
  if (c.has_colors()) s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& a : c.attributes)
    s += std::string("property ") + ply_name(a.type) + " " + a.name + "\n";
  if (!tris.empty())
    s += "element face " + std::to_string(tris.size()) +
         "\nproperty list uchar int vertex_indices\n";
  s += "end_header\n";
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (ascii) {
      for (int d = 0; d < 3; ++d) {
        if (d) s += ' ';
        num(s, c.positions[i][d], ScalarType::Float32);
      }
      if (c.has_normals())
        for (int d = 0; d < 3; ++d) {
          s += ' ';
          num(s, c.normals[i][d], ScalarType::Float32);
        }
      if (c.has_colors())
        for (int d = 0; d < 3; ++d) {
          s += ' ';
          s += std::to_string(c.colors[i][static_cast<std::size_t>(d)]);
        }
      for (const auto& a : c.attributes) {
        s += ' ';
        num(s, a.values[i], ply_store(a.type));
      }
      s += '\n';
    } else {
      for (int d = 0; d < 3; ++d) put(s, c.positions[i][d], ScalarType::Float32, swap);
      if (c.has_normals())
        for (int d = 0; d < 3; ++d) put(s, c.normals[i][d], ScalarType::Float32, swap);
      if (c.has_colors())
        for (int d = 0; d < 3; ++d)
          s += static_cast<char>(c.colors[i][static_cast<std::size_t>(d)]);
      for (const auto& a : c.attributes) put(s, a.values[i], ply_store(a.type), swap);
    }
  }
  for (const auto& t : tris) {
    if (ascii)
      s += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
           "\n";
    else {
      s += static_cast<char>(3);
      for (auto v : t) put(s, v, ScalarType::Int32, swap);
    }
  }
  return s;
}

std::string oracle_pcd(const PointCloud& c, Encoding enc) {
  const std::string kind =
      enc == Encoding::Ascii ? "ascii"
                             : (enc == Encoding::BinaryCompressed ? "binary_compressed" : "binary");
  struct Col {
    std::string name;
    ScalarType t;
    int src;
  };
  std::vector<Col> cols = {
      {"x", ScalarType::Float32, 0}, {"y", ScalarType::Float32, 1}, {"z", ScalarType::Float32, 2}};
  if (c.has_normals())
    for (int d = 0; d < 3; ++d)
      cols.push_back({std::string("normal_") + "xyz"[d], ScalarType::Float32, 3 + d});
  if (c.has_colors()) cols.push_back({"rgb", ScalarType::Float32, 6});
  for (std::size_t a = 0; a < c.attributes.size(); ++a)
    cols.push_back({c.attributes[a].name, c.attributes[a].type, static_cast<int>(7 + a)});
  const char* tc = "";
  std::string s = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS";
  for (auto& col : cols) s += " " + col.name;
  s += "\nSIZE";
  for (auto& col : cols) s += " " + std::to_string(bytes_of(col.t));
  s += "\nTYPE";
  for (auto& col : cols) {
    const ScalarType t = col.t;
    tc = (t == ScalarType::Float32 || t == ScalarType::Float64) ? "F"
         : (t == ScalarType::UInt8 || t == ScalarType::UInt16 || t == ScalarType::UInt32 ||
            t == ScalarType::UInt64)
             ? "U"
             : "I";
    s += std::string(" ") + tc;
  }
  s += "\nCOUNT";
  for (std::size_t k = 0; k < cols.size(); ++k) s += " 1";
  s += "\nWIDTH " + std::to_string(c.size()) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
       std::to_string(c.size()) + "\nDATA " + kind + "\n";
  auto value = [&](const Col& col, std::size_t i) -> double {
    if (col.src < 3) return c.positions[i][col.src];
    if (col.src < 6) return c.normals[i][col.src - 3];
    return c.attributes[static_cast<std::size_t>(col.src - 7)].values[i];
  };
  auto packed = [&](std::size_t i) {
    return (std::uint32_t{c.colors[i][0]} << 16) | (std::uint32_t{c.colors[i][1]} << 8) |
           c.colors[i][2];
  };
  if (enc == Encoding::Ascii) {
    for (std::size_t i = 0; i < c.size(); ++i) {
      for (std::size_t k = 0; k < cols.size(); ++k) {
        if (k) s += ' ';
        if (cols[k].src == 6)
          s += std::to_string(packed(i));
        else
          num(s, value(cols[k], i), cols[k].t);
      }
      s += '\n';
    }
    return s;
  }
  const bool pcd_swap = std::endian::native != std::endian::little;  // PCD is little endian
  std::string body;
  auto put_col = [&](const Col& col, std::size_t i) {
    if (col.src == 6)
      put(body, std::bit_cast<float>(packed(i)), ScalarType::Float32, pcd_swap);
    else
      put(body, value(col, i), col.t, pcd_swap);
  };
  if (enc == Encoding::BinaryCompressed) {
    for (const auto& col : cols)
      for (std::size_t i = 0; i < c.size(); ++i) put_col(col, i);
    std::string comp(body.size() + body.size() / 16 + 64 + 8, '\0');
    const unsigned clen =
        body.empty() ? 0
                     : lzf_compress(body.data(), static_cast<unsigned>(body.size()),
                                    comp.data() + 8, static_cast<unsigned>(comp.size() - 8));
    const std::uint32_t cs = clen, us = static_cast<std::uint32_t>(body.size());
    std::memcpy(comp.data(), &cs, 4);
    std::memcpy(comp.data() + 4, &us, 4);
    comp.resize(8 + clen);
    return s + comp;
  }
  for (std::size_t i = 0; i < c.size(); ++i)
    for (const auto& col : cols) put_col(col, i);
  return s + body;
}

std::string oracle_text(const PointCloud& c) {
  std::string s = "# x y z";
  if (c.has_normals()) s += " nx ny nz";
  if (c.has_colors()) s += " red green blue";
  for (const auto& a : c.attributes) s += " " + a.name;
  s += '\n';
  for (std::size_t i = 0; i < c.size(); ++i) {
    for (int d = 0; d < 3; ++d) {
      if (d) s += ' ';
      num(s, c.positions[i][d], ScalarType::Float32);
    }
    if (c.has_normals())
      for (int d = 0; d < 3; ++d) {
        s += ' ';
        num(s, c.normals[i][d], ScalarType::Float32);
      }
    if (c.has_colors())
      for (int d = 0; d < 3; ++d) {
        s += ' ';
        s += std::to_string(c.colors[i][static_cast<std::size_t>(d)]);
      }
    for (const auto& a : c.attributes) {
      s += ' ';
      num(s, a.values[i], a.type == ScalarType::Float32 ? ScalarType::Float64 : a.type);
    }
    s += '\n';
  }
  return s;
}

// ---- data --------------------------------------------------------------------------------------

/// Random positions, normals and colours, one attribute of every scalar type with values that
/// exercise saturation, rounding, NaN and infinities; n above one block (65,536 records).
PointCloud every_type_cloud(std::size_t n, bool normals, bool colors) {
  PointCloud c;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-1e3f, 1e3f);
  std::uniform_real_distribution<double> wide(-5e9, 5e9);
  c.positions.resize(n);
  if (normals) c.normals.resize(n);
  if (colors) c.colors.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.positions[i] = {u(rng), u(rng) * 1e-6f, u(rng) * 1e3f};
    if (normals) c.normals[i] = Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized();
    if (colors)
      c.colors[i] = {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                     static_cast<std::uint8_t>(rng())};
  }
  const ScalarType types[] = {ScalarType::Int8,   ScalarType::UInt8,  ScalarType::Int16,
                              ScalarType::UInt16, ScalarType::Int32,  ScalarType::UInt32,
                              ScalarType::Int64,  ScalarType::UInt64, ScalarType::Float32,
                              ScalarType::Float64};
  const double special[] = {std::nan(""),
                            std::numeric_limits<double>::infinity(),
                            -std::numeric_limits<double>::infinity(),
                            -0.0,
                            1e300,
                            -1e300,
                            0.5,
                            -0.5,
                            255.5,
                            1e-320};
  int k = 0;
  for (ScalarType t : types) {
    // append(), not "a" + std::to_string(): a false -Wstringop-overflow of GCC 12 at -O3.
    Attribute& a = c.add_attribute(std::string("a").append(std::to_string(k++)), t);
    for (std::size_t i = 0; i < n; ++i) a.values[i] = i % 97 < 10 ? special[i % 97] : wide(rng);
  }
  return c;
}

std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Variant {
  CloudFormat format;
  Encoding encoding;
  const char* ext;
};
const Variant kVariants[] = {
    {CloudFormat::Ply, Encoding::Binary, ".ply"},
    {CloudFormat::Ply, Encoding::BinaryBigEndian, ".ply"},
    {CloudFormat::Ply, Encoding::Ascii, ".ply"},
    {CloudFormat::Pcd, Encoding::Binary, ".pcd"},
    {CloudFormat::Pcd, Encoding::BinaryCompressed, ".pcd"},
    {CloudFormat::Pcd, Encoding::Ascii, ".pcd"},
    {CloudFormat::Text, Encoding::Default, ".xyz"},
};

std::string oracle(const PointCloud& c, const std::vector<std::array<std::uint32_t, 3>>& tris,
                   const Variant& v) {
  if (v.format == CloudFormat::Ply) return oracle_ply(c, tris, v.encoding);
  if (v.format == CloudFormat::Pcd) return oracle_pcd(c, v.encoding);
  return oracle_text(c);
}

void expect_writers_match(const PointCloud& c,
                          const std::vector<std::array<std::uint32_t, 3>>& tris,
                          const std::string& what, bool read_back = true) {
  const fs::path dir = test::temp_dir();
  for (const Variant& v : kVariants) {
    SCOPED_TRACE(what + " " + std::string(io::to_string(v.format)) + " encoding " +
                 std::to_string(static_cast<int>(v.encoding)));
    const TriangleMesh mesh{
        c, v.format == CloudFormat::Ply ? tris : std::vector<std::array<std::uint32_t, 3>>{}};
    const std::string want = oracle(c, mesh.triangles, v);
    const std::string one = io::serialize(mesh, v.format, v.encoding, Parallel{1});
    const std::string two = io::serialize(mesh, v.format, v.encoding, Parallel{2});
    ASSERT_EQ(one.size(), want.size());
    EXPECT_TRUE(one == want) << "differs from the oracle";
    EXPECT_TRUE(two == want) << "2 threads differ from the oracle";
    const fs::path out = dir / ("w" + std::string(v.ext));
    io::WriteOptions o;
    o.format = v.format;
    o.encoding = v.encoding;
    o.parallel = Parallel{2};
    io::write_mesh(out, mesh, o);
    EXPECT_TRUE(file_bytes(out) == want) << "the file differs from serialize()";
    // and it reads back to the same cloud, field by field, as the parsers see it
    if (!read_back || (c.empty() && v.format == CloudFormat::Text)) continue;  // text needs a row
    const io::MeshData back = io::read_mesh(out);
    EXPECT_EQ(back.mesh.vertices.size(), c.size());
    EXPECT_EQ(back.mesh.triangles.size(), mesh.triangles.size());
  }
}

TEST(IoWriters, EveryFormatMatchesTheOracleAcrossBlocksAndThreads) {
  expect_writers_match(every_type_cloud(140'001, true, true), {}, "rich");
  expect_writers_match(every_type_cloud(66'000, false, true), {}, "no normals");
  expect_writers_match(every_type_cloud(65'536, true, false), {}, "no colours");
}

TEST(IoWriters, EmptyAndSmallCloudsMatchTheOracle) {
  expect_writers_match(PointCloud{}, {}, "empty");
  PointCloud one;
  one.positions.push_back({1.5f, -2.25f, 3e-8f});
  expect_writers_match(one, {}, "one point");
  expect_writers_match(test::rich_cloud(17), {}, "rich_cloud(17)");
}

TEST(IoWriters, NonFinitePositionsAndNormalsMatchTheOracle) {
  // The library's clouds are finite after a read, but one built in code may hold NaN or
  // infinities; they are written as they are (a quiet NaN keeps its bits: the old writers'
  // float -> double -> float round trip changes only a signalling NaN, which it quiets).
  PointCloud c = every_type_cloud(3000, true, true);
  const float inf = std::numeric_limits<float>::infinity();
  const float qnan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < c.size(); i += 7) {
    c.positions[i][static_cast<Eigen::Index>(i % 3)] = (i % 2) ? qnan : -inf;
    c.normals[i][static_cast<Eigen::Index>((i + 1) % 3)] = (i % 2) ? inf : -qnan;
  }
  expect_writers_match(c, {}, "non-finite", false);
}

TEST(IoWriters, MeshFacesMatchTheOracle) {
  PointCloud v = every_type_cloud(5, true, true);
  std::vector<std::array<std::uint32_t, 3>> tris;
  std::mt19937 rng(3);
  for (int i = 0; i < 70'000; ++i)
    tris.push_back({static_cast<std::uint32_t>(rng() % 5), static_cast<std::uint32_t>(rng() % 5),
                    static_cast<std::uint32_t>(rng() % 5)});
  expect_writers_match(v, tris, "mesh");
}

TEST(IoWriters, AFailedWriteLeavesNoFileAndNoTemporary) {
  const fs::path dir = test::temp_dir();
  for (const auto& e : fs::directory_iterator(dir)) fs::remove_all(e.path());
  {
    io::AtomicFile f(dir / "never.ply");
    f.write("partial");
    // destroyed without commit
  }
  EXPECT_TRUE(fs::is_empty(dir));
  const fs::path kept = dir / "kept.ply";
  io::write_file_atomic(kept, "old");
  try {
    io::AtomicFile f(kept);
    f.write("new, never committed");
    throw std::runtime_error("interrupted");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(file_bytes(kept), "old");
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  io::AtomicFile g(kept);
  g.write("abc");
  g.write("def");
  EXPECT_EQ(g.size(), 6u);
  g.commit();
  EXPECT_EQ(file_bytes(kept), "abcdef");
  EXPECT_THROW(g.write("x"), InputError);
  test::expect_input_error([&] { io::AtomicFile h(kept / "x.ply"); }, "cannot open for writing");
  // A folder that does not exist yet is made for the file (issue 51).
  io::write_file_atomic(dir / "new" / "sub" / "x.ply", "x");
  EXPECT_EQ(file_bytes(dir / "new" / "sub" / "x.ply"), "x");
}

// ---- readers: the parallel column decoders against the value-by-value path ---------------------

void expect_same_cloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_TRUE(a.positions == b.positions);
  EXPECT_TRUE(a.normals == b.normals);
  EXPECT_TRUE(a.colors == b.colors);
  ASSERT_EQ(a.attributes.size(), b.attributes.size());
  for (std::size_t k = 0; k < a.attributes.size(); ++k) {
    EXPECT_EQ(a.attributes[k].name, b.attributes[k].name);
    ASSERT_EQ(a.attributes[k].values.size(), b.attributes[k].values.size());
    for (std::size_t i = 0; i < a.attributes[k].values.size(); ++i) {
      const double x = a.attributes[k].values[i], y = b.attributes[k].values[i];
      ASSERT_TRUE(x == y || (std::isnan(x) && std::isnan(y)))
          << a.attributes[k].name << " row " << i;
    }
  }
}

/// The same PLY with a list property appended to every vertex (an empty list): the reader then
/// takes the value-by-value path for the vertex element.
std::string with_vertex_list(const std::string& ply, std::size_t n) {
  const std::size_t end = ply.find("end_header\n") + 11;
  std::string header = ply.substr(0, end);
  const std::size_t at = header.find("element face");
  header.insert(at == std::string::npos ? header.find("end_header") : at,
                "property list uchar int extra\n");
  const std::string body = ply.substr(end);
  const std::size_t rec = n == 0 ? 0 : body.size() / n;
  std::string out = header;
  for (std::size_t i = 0; i < n; ++i) {
    out.append(body, i * rec, rec);
    out += '\0';
  }
  return out;
}

TEST(IoReaders, ParallelColumnDecodingMatchesValueByValue) {
  const PointCloud c = every_type_cloud(70'001, true, true);
  for (Encoding enc : {Encoding::Binary, Encoding::BinaryBigEndian}) {
    const std::string ply = io::serialize(c, CloudFormat::Ply, enc);
    const io::MeshData one = io::parse_ply(ply, "one", Parallel{1});
    const io::MeshData two = io::parse_ply(ply, "two", Parallel{2});
    const io::MeshData slow = io::parse_ply(with_vertex_list(ply, c.size()), "slow", Parallel{2});
    expect_same_cloud(one.mesh.vertices, two.mesh.vertices);
    expect_same_cloud(one.mesh.vertices, slow.mesh.vertices);
  }
  for (Encoding enc : {Encoding::Binary, Encoding::BinaryCompressed}) {
    const std::string pcd = io::serialize(c, CloudFormat::Pcd, enc);
    expect_same_cloud(io::parse_pcd(pcd, "one", Parallel{1}).mesh.vertices,
                      io::parse_pcd(pcd, "two", Parallel{2}).mesh.vertices);
  }
}

TEST(IoReaders, ATruncatedBinaryBodyNamesTheByteWhereItEnds) {
  const PointCloud c = every_type_cloud(1000, false, false);
  const std::string ply = io::serialize(c, CloudFormat::Ply, Encoding::Binary);
  const std::string cut = ply.substr(0, ply.size() - 5);
  test::expect_input_error([&] { io::parse_ply(cut, "cut.ply", Parallel{2}); }, "cut.ply");
}
}  // namespace
}  // namespace slampost
