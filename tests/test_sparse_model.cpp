// Sparse models with observations (COLMAP text/binary, stella_vslam msgpack), index lists on
// clouds (PLY list properties), and the rays that use them (visibility filter, OctoMap).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/filters/visibility.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

namespace slampost {
namespace {

// A small simulated map with its observer lists, as a model (keyframes named by their stamps).
const io::SparseModel& sim_model() {
  static const io::SparseModel m = [] {
    sim::SimParams sp = sim::preset("lab-flight");
    sp.seed = 3;
    const sim::SimResult s = sim::simulate(sp);
    io::SparseModel m;
    m.points = sim::map_with_observer_lists(s);
    m.points.attributes.clear();  // what the readers give back is compared below
    m.keyframes = s.keyframes;
    return m;
  }();
  return m;
}

void expect_same_model(const io::SparseModel& a, const io::SparseModel& b, bool stamps) {
  ASSERT_EQ(a.points.size(), b.points.size());
  for (std::size_t i = 0; i < a.points.size(); ++i)
    ASSERT_EQ(a.points.positions[i], b.points.positions[i]) << "point " << i;
  const IndexList *la = a.points.find_list("keyframes"), *lb = b.points.find_list("keyframes");
  ASSERT_TRUE(la && lb);
  EXPECT_EQ(la->offsets, lb->offsets);
  EXPECT_EQ(la->values, lb->values);
  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  for (std::size_t k = 0; k < a.keyframes.size(); ++k) {
    EXPECT_LT((a.keyframes.positions[k] - b.keyframes.positions[k]).norm(), 1e-9) << k;
    EXPECT_LT(a.keyframes.orientations[k].angularDistance(b.keyframes.orientations[k]), 1e-9);
    if (stamps) {
      EXPECT_NEAR(a.keyframes.stamps[k], b.keyframes.stamps[k], 1e-9);
    }
  }
  // What the readers derive from the lists.
  const Attribute* obs = b.points.find_attribute("observations");
  const Attribute* first = b.points.find_attribute("first_keyframe");
  ASSERT_TRUE(obs && first);
  for (std::size_t i = 0; i < b.points.size(); ++i) {
    ASSERT_EQ(obs->values[i], lb->of(i).size());
    ASSERT_EQ(first->values[i], lb->of(i).front());
  }
}

TEST(SparseModel, ColmapTextAndBinaryRoundTrip) {
  const io::SparseModel& m = sim_model();
  ASSERT_GT(m.points.size(), 1000u);
  for (const bool binary : {false, true}) {
    const auto f = io::serialize_colmap(m, binary);
    const io::SparseModel r = binary ? io::parse_colmap_binary(f[0], f[1], f[2], "mem")
                                     : io::parse_colmap_text(f[0], f[1], f[2], "mem");
    SCOPED_TRACE(binary ? "binary" : "text");
    expect_same_model(m, r, true);
    EXPECT_EQ(r.report.format, "colmap");
    EXPECT_TRUE(r.keyframes.has_stamps());  // the names are the stamps
    EXPECT_TRUE(r.report.notes.empty()) << r.report.notes.front();
  }
}

TEST(SparseModel, StellaVslamRoundTrip) {
  const io::SparseModel& m = sim_model();
  const std::string b = io::serialize_stella_msgpack(m);
  const io::SparseModel r = io::parse_stella_msgpack(b, "mem.msg");
  expect_same_model(m, r, true);
  EXPECT_EQ(r.report.encoding, "msgpack");
  EXPECT_TRUE(r.points.find_attribute("visible"));
}

// An independent oracle: a model written by hand, with COLMAP's conventions (world -> camera
// quaternion w x y z, centre -R^T t), read as text; the same values as binary bytes built here.
TEST(SparseModel, ColmapTextByHand) {
  const std::string cams = "# comment\n7 PINHOLE 640 480 500 501 320 240\n";
  const double h = std::sqrt(0.5);
  const std::string imgs =
      "# Image list\n"
      "3 1 0 0 0 1 2 3 7 b.png\n"
      "10 20 -1 30 40 5\n"
      "2 " +
      std::to_string(h) + " 0 0 " + std::to_string(h) +
      " 1 0 0 7 a.png\n"
      "\n";  // an image without 2D points
  const std::string pts =
      "# points\n"
      "5 0.5 0.25 2 255 0 10 0.7 3 1 2 0\n"
      "9 1 1 1 1 2 3 0.1 3 0\n";
  const io::SparseModel m = io::parse_colmap_text(cams, imgs, pts, "hand");
  ASSERT_EQ(m.keyframes.size(), 2u);
  // Name order: a.png (id 2) first. R = rotation of 90 degrees about z; centre = -R^T t.
  EXPECT_EQ(m.keyframe_names[0], "a.png");
  EXPECT_EQ(m.keyframe_ids[0], 2u);
  EXPECT_NEAR((m.keyframes.positions[0] - Eigen::Vector3d(0, 1, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((m.keyframes.positions[1] - Eigen::Vector3d(-1, -2, -3)).norm(), 0, 1e-12);
  EXPECT_FALSE(m.keyframes.has_stamps());
  ASSERT_EQ(m.cameras.size(), 1u);
  EXPECT_EQ(m.cameras[0].params, (std::vector<double>{500, 501, 320, 240}));
  ASSERT_EQ(m.points.size(), 2u);
  EXPECT_EQ(m.points.positions[0], Eigen::Vector3f(0.5f, 0.25f, 2.0f));
  EXPECT_EQ(m.points.colors[0], (Color{255, 0, 10}));
  const IndexList* l = m.points.find_list("keyframes");
  EXPECT_EQ(std::vector<std::uint32_t>(l->of(0).begin(), l->of(0).end()),
            (std::vector<std::uint32_t>{0, 1}));  // images 3 and 2 -> keyframes 1 and 0
  EXPECT_EQ(std::vector<std::uint32_t>(l->of(1).begin(), l->of(1).end()),
            (std::vector<std::uint32_t>{1}));
  EXPECT_EQ(m.points.find_attribute("error")->values[0], 0.7);
  EXPECT_EQ(m.points.find_attribute("point_id")->values[1], 9);
  EXPECT_EQ(m.points.find_attribute("first_keyframe")->values[1], 1);
  // Image 2 has no 2D points, so "2 0" names one it lacks: a note.
  ASSERT_EQ(m.report.notes.size(), 2u);
  EXPECT_NE(m.report.notes[0].find("1 track entries"), std::string::npos);
  EXPECT_NE(m.report.notes[1].find("not times"), std::string::npos);
}

TEST(SparseModel, ImageNamesThatAreTimes) {
  const std::string cams = "1 SIMPLE_PINHOLE 10 10 5 5 5\n";
  const std::string imgs =
      "1 1 0 0 0 0 0 0 1 cam0/1403636579763555584.png\n\n"
      "2 1 0 0 0 0 0 1 1 cam0/1403636579713555456.png\n\n";
  const io::SparseModel m = io::parse_colmap_text(cams, imgs, "", "t");
  ASSERT_TRUE(m.keyframes.has_stamps());
  EXPECT_EQ(m.keyframe_ids[0], 2u);  // time order
  EXPECT_NEAR(m.keyframes.stamps[0], 1403636579.713555456, 1e-6);
  EXPECT_NEAR(m.keyframes.stamps[1], 1403636579.763555584, 1e-6);
  const std::string tum = "1 1 0 0 0 0 0 0 1 rgb/1305031102.175304.png\n\n";
  EXPECT_NEAR(io::parse_colmap_text(cams, tum, "", "t").keyframes.stamps[0], 1305031102.175304,
              1e-6);
}

// Every way a file can be wrong gives InputError naming the file and the line or byte; truncated
// binary files at every length, and counts declared far beyond the bytes, never allocate.
TEST(SparseModel, BadColmapFilesAreLocatedErrors) {
  const std::string cams = "1 PINHOLE 640 480 500 500 320 240\n";
  const std::string imgs = "1 1 0 0 0 0 0 0 1 a.png\n1 2 -1\n";
  auto fails = [&](const std::string& c, const std::string& i, const std::string& p,
                   const std::string& where) {
    try {
      io::parse_colmap_text(c, i, p, "m");
      ADD_FAILURE() << "no error for " << where;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  };
  fails("1 PINHOL 640 480 1 2 3 4\n", imgs, "", "m/cameras.txt:1");
  fails("1 PINHOLE 640 480 1 2 3\n", imgs, "", "m/cameras.txt:1");
  fails(cams, "1 1 0 0 0 0 0 0 2 a.png\n\n", "", "m/images.txt:1");  // unknown camera
  fails(cams, "1 1 0 0 0 0 0 0 1 a.png\n1 2\n", "", "m/images.txt:2");
  fails(cams, "1 0 0 0 0 0 0 0 1 a.png\n\n", "", "m/images.txt:1");  // zero quaternion
  fails(cams, imgs, "1 0 0 0 1 2 3 0.5 4 0\n", "m/points3D.txt:1");  // unknown image
  fails(cams, imgs, "1 0 0 0 1 2 300 0.5 1 0\n", "m/points3D.txt:1");
  fails(cams, imgs, "\n\n1 0 0 0 1 2 3 0.5 1\n", "m/points3D.txt:3");
  fails(cams, imgs, "1 0 0 0 1 2 3 0.5 1 0\n1 0 0 0 1 2 3 0.5 1 0\n", "m/points3D.txt:2");

  const auto f = io::serialize_colmap(sim_model(), true);
  for (int file = 0; file < 3; ++file) {
    std::array<std::string, 3> g = f;
    const std::size_t step = std::max<std::size_t>(1, f[file].size() / 300);
    for (std::size_t len = 0; len < f[file].size(); len += step) {
      g[file] = f[file].substr(0, len);
      try {
        io::parse_colmap_binary(g[0], g[1], g[2], "m");
        // A prefix can be a shorter valid file only if it ends exactly at a record: never here,
        // since each file starts with its count.
        ADD_FAILURE() << "file " << file << " cut at " << len << " read without error";
      } catch (const InputError& e) {
        ASSERT_NE(std::string(e.what()).find("byte"), std::string::npos) << e.what();
      }
    }
  }
  std::array<std::string, 3> g = f;
  g[2].replace(0, 8, std::string("\xff\xff\xff\xff\xff\xff\xff\x0f", 8));  // 2^60 points
  EXPECT_THROW(io::parse_colmap_binary(g[0], g[1], g[2], "m"), InputError);
}

TEST(SparseModel, BadStellaFilesAreLocatedErrors) {
  const std::string b = io::serialize_stella_msgpack(sim_model());
  const std::size_t step = std::max<std::size_t>(1, b.size() / 400);
  for (std::size_t len = 0; len < b.size(); len += step) {
    try {
      io::parse_stella_msgpack(b.substr(0, len), "m.msg");
      ADD_FAILURE() << "cut at " << len << " read without error";
    } catch (const InputError& e) {
      ASSERT_NE(std::string(e.what()).find("m.msg: byte"), std::string::npos) << e.what();
    }
  }
  // A map declaring 2^32-1 pairs in 5 bytes; an array of 2^32-1 items.
  EXPECT_THROW(io::parse_stella_msgpack(std::string("\xdf\xff\xff\xff\xff", 5), "m"), InputError);
  EXPECT_THROW(io::parse_stella_msgpack(std::string("\x81\xa1k\xdd\xff\xff\xff\xff", 8), "m"),
               InputError);
  // Valid msgpack, wrong schema: the key path is named.
  try {
    const std::string b2 = std::string("\x83\xa7") + "cameras" + "\x80\xa9" + "landmarks" +
                           "\x80\xa9" + "keyframes" + "\x81\xa1" + "1" + "\x80";
    io::parse_stella_msgpack(b2, "m");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("keyframes[\"1\"]: expected the key \"ts\""),
              std::string::npos)
        << e.what();
  }
}

// A PLY vertex list property is the cloud's index list, in every encoding, and select() keeps
// it; a list longer than 255 gets a ushort count.
TEST(SparseModel, PlyIndexListsRoundTrip) {
  PointCloud c;
  IndexList l{"keyframes", {0}, {}};
  for (std::uint32_t i = 0; i < 50; ++i) {
    c.positions.emplace_back(static_cast<float>(i), 0.5f, -1.0f);
    std::vector<std::uint32_t> e;
    for (std::uint32_t k = 0; k < (i == 7 ? 300u : i % 4); ++k) e.push_back(k * 3 + i);
    l.push_back(e);
  }
  c.lists.push_back(l);
  c.add_attribute("observations", ScalarType::Int32, 2);
  for (const auto enc :
       {io::Encoding::Ascii, io::Encoding::Binary, io::Encoding::BinaryBigEndian}) {
    const std::string s = io::serialize(c, io::CloudFormat::Ply, enc);
    EXPECT_NE(s.find("property list ushort uint keyframes"), std::string::npos);
    const io::MeshData d = io::parse_ply(s, "x.ply");
    const IndexList* r = d.mesh.vertices.find_list("keyframes");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->offsets, l.offsets);
    EXPECT_EQ(r->values, l.values);
    EXPECT_EQ(d.mesh.vertices.find_attribute("observations")->values[3], 2);
    EXPECT_TRUE(d.report.notes.empty());
  }
  const std::vector<std::uint32_t> pick{7, 2};
  const PointCloud s = c.select(pick);
  EXPECT_EQ(s.lists[0].of(0).size(), 300u);
  EXPECT_EQ(s.lists[0].of(1).front(), 2u);
  // The shape of docs/EXPORT.md's ORB-SLAM export: int counts and items beside scalars.
  const std::string orb =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nproperty int observations\nproperty float found_ratio\n"
      "property int first_keyframe\nproperty list int int keyframes\nend_header\n"
      "0.5 -0.1 2.3 3 0.9 0 3 0 4 9\n0.4 -0.1 2.2 2 1 4 2 4 9\n";
  const io::MeshData e = io::parse_ply(orb, "orb.ply");
  const IndexList* el = e.mesh.vertices.find_list("keyframes");
  ASSERT_TRUE(el);
  EXPECT_EQ(el->offsets, (std::vector<std::uint32_t>{0, 3, 5}));
  EXPECT_EQ(el->values, (std::vector<std::uint32_t>{0, 4, 9, 4, 9}));
  EXPECT_EQ(e.mesh.vertices.find_attribute("first_keyframe")->values[1], 4);
  EXPECT_FLOAT_EQ(static_cast<float>(e.mesh.vertices.find_attribute("found_ratio")->values[0]),
                  0.9f);
  // A negative entry is an error at its line.
  const std::string bad =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nproperty list uchar int keyframes\nend_header\n0 0 0 1 4\n0 0 0 2 1 -3\n";
  try {
    io::parse_ply(bad, "b.ply");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.ply:10"), std::string::npos) << e.what();
  }
}

// read_cloud takes a model folder (or sparse/0 under it) and a msgpack file.
TEST(SparseModel, ReadCloudDetectsModels) {
  test::TempDirs tmp;
  const auto dir =
      std::filesystem::temp_directory_path() / ("slampost_model_" + std::to_string(::getpid()));
  tmp.dirs.push_back(dir);
  io::write_colmap_model(dir / "sparse" / "0", sim_model(), true);
  EXPECT_TRUE(io::is_sparse_model(dir));
  EXPECT_TRUE(io::is_sparse_model(dir / "sparse" / "0" / "images.bin"));
  const io::CloudData c = io::read_cloud(dir);
  EXPECT_EQ(c.cloud.size(), sim_model().points.size());
  EXPECT_TRUE(c.cloud.find_list("keyframes"));
  EXPECT_EQ(c.report.format, "colmap");
  { std::ofstream(dir / "map.msg", std::ios::binary) << io::serialize_stella_msgpack(sim_model()); }
  EXPECT_TRUE(io::is_sparse_model(dir / "map.msg"));
  EXPECT_EQ(io::read_cloud(dir / "map.msg").report.format, "stella_vslam");
  EXPECT_FALSE(io::is_sparse_model(dir / "map.ply"));
}

// Rays from the cloud's own lists are exactly the rays from the explicit observer lists, and
// the OctoMap with lists equals one built from a cloud holding each point once per observer
// (with that keyframe as its first_keyframe), in the same order.
TEST(SparseModel, RaysUseTheCloudsLists) {
  sim::SimParams sp = sim::preset("lab-flight");
  sp.seed = 4;
  const sim::SimResult s = sim::simulate(sp);
  const PointCloud listed = sim::map_with_observer_lists(s);
  filters::VisibilityParams p;
  p.tolerance = 0.02;
  p.margin = 0.1;
  p.min_rays = 2;
  const filters::VisibilityResult a = filters::visibility_filter(listed, s.keyframes, p);
  filters::VisibilityParams q = p;
  q.observer_offsets = s.observer_offsets;
  q.observers = s.observers;
  const filters::VisibilityResult b = filters::visibility_filter(s.map, s.keyframes, q);
  EXPECT_EQ(a.removed, b.removed);
  EXPECT_EQ(a.rays_through, b.rays_through);
  EXPECT_EQ(a.origin_from_lists, s.map.size());
  EXPECT_EQ(a.rays, s.observers.size());

  PointCloud expanded;
  std::vector<double> kf;
  for (std::size_t i = 0; i < s.map.size(); ++i)
    for (std::uint32_t j = s.observer_offsets[i]; j < s.observer_offsets[i + 1]; ++j) {
      expanded.positions.push_back(s.map.positions[i]);
      kf.push_back(s.observers[j]);
    }
  expanded.attributes.push_back({"first_keyframe", ScalarType::Int32, kf});
  octo::OccupancyParams op;
  op.resolution = 0.25;
  const octo::OccupancyMap m1 = octo::build_occupancy_map(listed, s.keyframes, op);
  const octo::OccupancyMap m2 = octo::build_occupancy_map(expanded, s.keyframes, op);
  EXPECT_EQ(m1.build_stats.origin_from_list, s.map.size());
  EXPECT_EQ(m1.build_stats.rays, s.observers.size());
  EXPECT_EQ(m1.build_stats.scans, m2.build_stats.scans);
  EXPECT_EQ(m1.occupied_keys(), m2.occupied_keys());
  EXPECT_EQ(m1.stats().free_leaves, m2.stats().free_leaves);
}

}  // namespace
}  // namespace slampost

namespace slampost {
namespace {

const std::filesystem::path kCyprus =
    std::filesystem::path(SLAMPOST_SOURCE_DIR) / "tests" / "data" / "colmap_cyprus";

// A real COLMAP 3.8 model (tests/data/colmap_cyprus/README.md), read with the figures COLMAP's
// own `colmap model_analyzer` prints for it: 1 camera, 9 images, 1,180 points, 4,811
// observations (11 of them a second keypoint of the same image, listed once here), mean
// reprojection error 0.692102 px.
TEST(SparseModel, RealColmapModel) {
  const io::SparseModel m = io::read_sparse_model(kCyprus);
  EXPECT_EQ(m.format, io::ModelFormat::ColmapBinary);
  ASSERT_EQ(m.cameras.size(), 1u);
  EXPECT_EQ(m.cameras[0].model, "SIMPLE_RADIAL");
  EXPECT_EQ(m.cameras[0].width, 1500u);
  EXPECT_EQ(m.cameras[0].height, 1000u);
  EXPECT_EQ(m.keyframes.size(), 9u);
  EXPECT_EQ(m.points.size(), 1180u);
  EXPECT_EQ(m.report.points_in_file, 1180u);
  for (std::size_t k = 1; k < m.keyframe_names.size(); ++k)
    EXPECT_LT(m.keyframe_names[k - 1], m.keyframe_names[k]);
  EXPECT_EQ(m.keyframe_names.front().substr(0, 4), "DSC_");
  const io::ModelStats s = io::model_stats(m);
  EXPECT_EQ(s.observations, 4811u - 11u);
  ASSERT_EQ(m.report.notes.size(), 2u);  // the names are not times; the repeats
  EXPECT_EQ(m.report.notes[1].substr(0, 16), "11 observations ");
  EXPECT_EQ(s.min_track, 2u);
  EXPECT_NEAR(s.mean_error, 0.692102, 1e-6);
  // Each point lies in front of the cameras that observed it (a real reconstruction).
  const IndexList* l = m.points.find_list("keyframes");
  std::size_t behind = 0;
  for (std::size_t i = 0; i < m.points.size(); ++i)
    for (const std::uint32_t k : l->of(i)) {
      const Eigen::Vector3d d = m.keyframes.orientations[k].conjugate() *
                                (m.points.positions[i].cast<double>() - m.keyframes.positions[k]);
      behind += d.z() <= 0;
    }
  EXPECT_EQ(behind, 0u);
  // Written as text and binary by slampost, read back the same.
  for (const bool binary : {false, true}) {
    const auto f = io::serialize_colmap(m, binary);
    const io::SparseModel r = binary ? io::parse_colmap_binary(f[0], f[1], f[2], "mem")
                                     : io::parse_colmap_text(f[0], f[1], f[2], "mem");
    expect_same_model(m, r, false);
    EXPECT_EQ(r.keyframe_names, m.keyframe_names);
    EXPECT_EQ(r.cameras[0].params, m.cameras[0].params);
  }
  // As a stella_vslam map: the same geometry, SIMPLE_RADIAL (f cx cy k) as Perspective; and
  // from there back to COLMAP as FULL_OPENCV.
  const io::SparseModel s2 = io::parse_stella_msgpack(io::serialize_stella_msgpack(m), "mem.msg");
  expect_same_model(m, s2, false);
  const std::vector<double>& p = m.cameras[0].params;
  EXPECT_EQ(s2.cameras[0].model, "Perspective");
  EXPECT_EQ(s2.cameras[0].params, (std::vector<double>{p[0], p[0], p[1], p[2], p[3], 0, 0, 0, 0}));
  const auto f = io::serialize_colmap(s2, true);
  const io::SparseModel c2 = io::parse_colmap_binary(f[0], f[1], f[2], "mem");
  EXPECT_EQ(c2.cameras[0].model, "FULL_OPENCV");
  expect_same_model(m, c2, false);
}

#ifdef SLAMPOST_CLI
// The commands on a model: info, convert (PLY with the lists, the keyframes as TUM), process end
// to end without --keyframes, report again from its folder; a damaged model is exit 1 with the
// file and byte.
TEST(SparseModel, CommandsOnAModel) {
  const std::filesystem::path dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(test::run_cli_merged("info " + kCyprus.string() + " --json", &out), 0) << out;
  EXPECT_NE(out.find("\"keyframes\": 9"), std::string::npos) << out;
  EXPECT_NE(out.find("\"mean_per_point\""), std::string::npos) << out;
  const auto ply = dir / "cy.ply", kf = dir / "kf.txt";
  ASSERT_EQ(test::run_cli_merged("convert " + kCyprus.string() + " " + ply.string() +
                                     " --keyframes-out " + kf.string(),
                                 &out),
            0)
      << out;
  // It says what it wrote: the keyframes too.
  EXPECT_NE(out.find("; 9 keyframes -> " + kf.string() + " (TUM)"), std::string::npos) << out;
  const io::CloudData c = io::read_cloud(ply);
  const io::SparseModel m = io::read_sparse_model(kCyprus);
  ASSERT_TRUE(c.cloud.find_list("keyframes"));
  EXPECT_EQ(c.cloud.find_list("keyframes")->values, m.points.find_list("keyframes")->values);
  const auto p1 = dir / "p1", p2 = dir / "p2";
  ASSERT_EQ(
      test::run_cli_merged(
          "process --map " + kCyprus.string() + " --out " + p1.string() + " --quiet --json", &out),
      0)
      << out;
  EXPECT_NE(out.find("\"keyframes_file_format\": \"model\""), std::string::npos);
  EXPECT_NE(out.find("\"origin_from_lists\": 1163"), std::string::npos) << out;
  // The same job from the converted files: the same map.
  ASSERT_EQ(test::run_cli_merged("process --map " + ply.string() + " --keyframes " + kf.string() +
                                     " --out " + p2.string() + " --quiet",
                                 &out),
            0)
      << out;
  EXPECT_EQ(io::read_cloud(p1 / "map.ply").cloud.positions,
            io::read_cloud(p2 / "map.ply").cloud.positions);
  ASSERT_EQ(test::run_cli_merged("report " + p1.string() + " --quiet", &out), 0) << out;
  // A sweep over the model: its keyframes serve the visibility stage.
  {
    std::ofstream(dir / "sweep.yaml")
        << "datasets:\n  - {map: " << kCyprus.string()
        << "}\nchain:\n  - one-of: [none, {statistical: {k: [10, 20]}}]\n  - visibility: {}\n";
  }
  ASSERT_EQ(test::run_cli_merged("sweep " + (dir / "sweep.yaml").string() + " --out " +
                                     (dir / "sw").string() + " --quiet",
                                 &out),
            0)
      << out;
  std::ifstream rows(dir / "sw" / "rows.jsonl");
  std::size_t lines = 0;
  for (std::string line; std::getline(rows, line);)
    lines += line.find("\"combination\":") != std::string::npos;
  EXPECT_EQ(lines, 3u);
  // A filter on the model uses its keyframes and lists; a cloud without keyframes is refused.
  ASSERT_EQ(test::run_cli_merged("filter visibility " + kCyprus.string() + " " +
                                     (dir / "v.ply").string() + " --json",
                                 &out),
            0)
      << out;
  EXPECT_NE(out.find("\"origin_from_lists\": 1180"), std::string::npos) << out;
  EXPECT_EQ(test::run_cli_merged(
                "filter visibility " + ply.string() + " " + (dir / "v2.ply").string(), &out),
            2);
  EXPECT_NE(out.find("--keyframes is required"), std::string::npos) << out;
  // A stella_vslam map cut short: exit 1, the file and the byte.
  {
    const std::string b = io::serialize_stella_msgpack(m);
    std::ofstream(dir / "cut.msg", std::ios::binary) << b.substr(0, b.size() - 7);
  }
  EXPECT_EQ(test::run_cli_merged("info " + (dir / "cut.msg").string(), &out), 1);
  EXPECT_NE(out.find("cut.msg: byte"), std::string::npos) << out;
  // Damaged: points3D.bin cut short.
  const auto bad = dir / "bad";
  std::filesystem::create_directories(bad);
  for (const char* f : {"cameras.bin", "images.bin"})
    std::filesystem::copy_file(kCyprus / f, bad / f);
  {
    std::ifstream in(kCyprus / "points3D.bin", std::ios::binary);
    std::string b((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(bad / "points3D.bin", std::ios::binary) << b.substr(0, b.size() / 2);
  }
  EXPECT_EQ(test::run_cli_merged(
                "process --map " + bad.string() + " --out " + (dir / "p3").string(), &out),
            1);
  EXPECT_NE(out.find("points3D.bin: byte"), std::string::npos) << out;
}

// convert writes models: a cloud with its observer lists and --keyframes as a COLMAP folder,
// that as a stella_vslam map, that as a COLMAP text folder (image names from the stamps again),
// each the same model; and refuses what would lose or overwrite something.
TEST(SparseModel, ConvertWritesModels) {
  const std::filesystem::path dir = test::temp_dir();
  const io::SparseModel& m = sim_model();
  const auto ply = dir / "map.ply", kf = dir / "kf.txt";
  io::write_cloud(ply, m.points);
  io::write_trajectory(kf, m.keyframes, io::TrajectoryFormat::Tum);
  std::string out;
  const auto colmap = dir / "colmap", msg = dir / "map.msg", text = dir / "text";
  ASSERT_EQ(test::run_cli_merged("convert " + ply.string() + " " + colmap.string() +
                                     "/ --keyframes " + kf.string() + " --json",
                                 &out),
            0)
      << out;
  EXPECT_NE(out.find("\"output_format\": \"colmap-binary\""), std::string::npos) << out;
  // A cloud has no camera: the default one, and a note that says so.
  EXPECT_NE(out.find("\"camera\": \"default\""), std::string::npos) << out;
  EXPECT_NE(out.find("no camera given: the model gets one PINHOLE camera of 640 x 480"),
            std::string::npos)
      << out;
  expect_same_model(m, io::read_sparse_model(colmap), true);
  // --camera gives the real one, written as COLMAP's PINHOLE and read back.
  const auto cam = dir / "camera.yaml", withcam = dir / "withcam";
  io::write_file_atomic(cam,
                        "width: 752\nheight: 480\nfx: 458.6\nfy: 457.3\ncx: 367.2\ncy: 248.4\n");
  ASSERT_EQ(test::run_cli_merged("convert " + ply.string() + " " + withcam.string() +
                                     "/ --keyframes " + kf.string() + " --camera " + cam.string(),
                                 &out),
            0)
      << out;
  EXPECT_EQ(out.find("no camera given"), std::string::npos) << out;
  const io::SparseModel wc = io::read_sparse_model(withcam);
  ASSERT_EQ(wc.cameras.size(), 1u);
  EXPECT_EQ(wc.cameras[0].model, "PINHOLE");
  EXPECT_EQ(wc.cameras[0].width, 752u);
  EXPECT_EQ(wc.cameras[0].params, (std::vector<double>{458.6, 457.3, 367.2, 248.4}));
  ASSERT_EQ(test::run_cli_merged("convert " + colmap.string() + " " + msg.string(), &out), 0)
      << out;
  expect_same_model(m, io::read_sparse_model(msg), true);
  ASSERT_EQ(
      test::run_cli_merged("convert " + msg.string() + " " + text.string() + " --ascii", &out), 0)
      << out;
  ASSERT_TRUE(std::filesystem::is_regular_file(text / "points3D.txt"));
  expect_same_model(m, io::read_sparse_model(text), true);
  // Refused, exit 2, nothing written: into the input model's own folder; lists without their
  // keyframes; keyframes for a model or a cloud output; encodings a model does not have.
  const std::string before = io::read_file(colmap / "points3D.bin");
  for (const std::string& bad :
       {colmap.string() + " " + colmap.string() + " --ascii",
        (colmap / "images.bin").string() + " " + colmap.string(),
        ply.string() + " " + (dir / "nokf").string(),
        colmap.string() + " " + (dir / "c2").string() + " --keyframes " + kf.string(),
        ply.string() + " " + (dir / "x.pcd").string() + " --keyframes " + kf.string(),
        msg.string() + " " + (dir / "y.msg").string() + " --binary",
        colmap.string() + " " + (dir / "c3").string() + " --compressed",
        colmap.string() + " " + (dir / "c4").string() + " --camera " + cam.string(),
        ply.string() + " " + (dir / "x.pcd").string() + " --camera " + cam.string()}) {
    EXPECT_EQ(test::run_cli_merged("convert " + bad, &out), 2) << bad << ": " << out;
    EXPECT_NE(out.find("error"), std::string::npos) << out;
  }
  EXPECT_TRUE(io::read_file(colmap / "points3D.bin") == before);
  EXPECT_FALSE(std::filesystem::exists(colmap / "points3D.txt"));
  for (const char* f : {"nokf", "c2", "x.pcd", "y.msg", "c3", "c4"})
    EXPECT_FALSE(std::filesystem::exists(dir / f)) << f;
}
#endif

}  // namespace
}  // namespace slampost
