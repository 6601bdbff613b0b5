// Headless renders (render/render.hpp): three coloured boxes seen from every view, the pixel at
// each box's projected centre has the box's colour (or the nearer box's where they overlap);
// the same image for 1 and 2 threads; the colour map, the bars, PNG output and bad input.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "../src/render/overlay.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/render/render.hpp"
#include "test_util.hpp"

using namespace slampost;
using render::Rgb;

namespace {

/// Points on the surface of the box [lo, lo + size], about 40,000 per unit of area.
PointCloud box(const Eigen::Vector3f& lo, float size, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<float> u(0.0f, size);
  PointCloud c;
  for (int face = 0; face < 6; ++face)
    for (int i = 0; i < 40000; ++i) {
      Eigen::Vector3f q(u(g), u(g), u(g));
      q[face / 2] = face % 2 ? size : 0.0f;
      c.positions.push_back(lo + q);
    }
  return c;
}

struct Scene {
  // Red at x 0..1, green at x 2..3, blue at x 4..5; all at y, z in 0..1.
  PointCloud r = box({0, 0, 0}, 1, 1), g = box({2, 0, 0}, 1, 2), b = box({4, 0, 0}, 1, 3);
  const Rgb red{220, 40, 40}, green{40, 170, 60}, blue{40, 90, 220};
  render::RenderParams params(render::View v, int threads) const {
    render::RenderParams p;
    p.width = 600;
    p.height = 400;
    p.view = v;
    p.parallel = Parallel{threads};
    for (auto [c, col] : {std::pair{&r, red}, {&g, green}, {&b, blue}}) {
      render::Layer l;
      l.cloud = c;
      l.color = render::ColorMode::Fixed;
      l.fixed = col;
      p.layers.push_back(l);
    }
    return p;
  }
};

Rgb pixel(const render::RenderResult& r, const Eigen::Vector3d& w) {
  const auto px = r.pixel_of(w);
  EXPECT_TRUE(px.has_value());
  return r.image.at(static_cast<int>(px->x()), static_cast<int>(px->y()));
}

}  // namespace

TEST(Render, ThreeBoxesInEveryViewAndAnyThreadCount) {
  const Scene s;
  const Eigen::Vector3d cr(0.5, 0.5, 0.5), cg(2.5, 0.5, 0.5), cb(4.5, 0.5, 0.5);
  for (auto v :
       {render::View::Top, render::View::Front, render::View::Side, render::View::Perspective}) {
    SCOPED_TRACE(render::to_string(v));
    const render::RenderResult a = render::render(s.params(v, 1));
    const render::RenderResult b = render::render(s.params(v, 2));
    EXPECT_EQ(a.image.rgb, b.image.rgb);  // the same pixels for any thread count
    if (v == render::View::Side) {
      // Looking along +x, the boxes are behind one another: the red one is nearest.
      EXPECT_EQ(pixel(a, cg), s.red);
      EXPECT_EQ(pixel(a, cb), s.red);
    } else {
      EXPECT_EQ(pixel(a, cr), s.red);
      EXPECT_EQ(pixel(a, cg), s.green);
      EXPECT_EQ(pixel(a, cb), s.blue);
    }
    // Between the boxes (x = 1.5, 3.5) is background in the top and front views.
    if (v == render::View::Top || v == render::View::Front) {
      EXPECT_EQ(pixel(a, {1.5, 0.5, 0.5}), (Rgb{255, 255, 255}));
      EXPECT_EQ(pixel(a, {3.5, 0.5, 0.5}), (Rgb{255, 255, 255}));
      // Orthographic: 5 units across 90 % of the width left of the colour bar (none here).
      EXPECT_NEAR(a.units_per_pixel, 5.0 / (0.9 * 600), 1e-9);
    }
  }
}

TEST(Render, HeightColoursTheColourBarAndTheScaleBar) {
  const Scene s;
  render::RenderParams p = s.params(render::View::Front, 2);
  p.width = 800;
  for (auto& l : p.layers) l.color = render::ColorMode::Height;
  const render::RenderResult r = render::render(p);
  EXPECT_NEAR(r.value_min, 0.0, 1e-6);
  EXPECT_NEAR(r.value_max, 1.0, 1e-6);
  // Front view: the bottom of a box is the low end of the map, its top the high end.
  // (a splat covers 3 x 3 pixels of about 0.01 each: within a few levels of the exact height)
  auto near = [](Rgb a, Rgb b) {
    for (int k = 0; k < 3; ++k)
      if (std::abs(int(a[k]) - int(b[k])) > 8) return false;
    return true;
  };
  EXPECT_TRUE(near(pixel(r, {2.5, 0.0, 0.02}), render::color_map(0.02)));
  EXPECT_TRUE(near(pixel(r, {2.5, 0.0, 0.98}), render::color_map(0.98)));
  EXPECT_FALSE(near(pixel(r, {2.5, 0.0, 0.5}), render::color_map(0.02)));
  // The colour bar: its top row is the map's high end, at the right edge.
  EXPECT_EQ(r.image.at(800 - 15, 400 / 5), render::color_map(1.0));
  EXPECT_EQ(r.image.at(800 - 15, 400 - 400 / 5), render::color_map(0.0));
  // The scale bar: dark pixels at the bottom left.
  EXPECT_EQ(r.image.at(40, 400 - 23), (Rgb{30, 30, 30}));
  // The colour map's ends are viridis's.
  EXPECT_EQ(render::color_map(0), (Rgb{68, 1, 84}));
  EXPECT_EQ(render::color_map(1), (Rgb{253, 231, 37}));
}

TEST(Render, AnotherUpAxisRendersTheSceneAsIfItWereTurnedToZUp) {
  // The scene with -y up (KITTI's camera frame): world = M^T z-up, M the rows x, z, -y. Every
  // view, height colours included, is the z-up scene's image, pixel for pixel.
  const Scene s;
  auto turned = [](const PointCloud& c) {
    PointCloud t;
    for (const auto& q : c.positions) t.positions.emplace_back(q.x(), -q.z(), q.y());
    return t;
  };
  const PointCloud r2 = turned(s.r), g2 = turned(s.g), b2 = turned(s.b);
  for (const auto v :
       {render::View::Top, render::View::Front, render::View::Side, render::View::Perspective}) {
    render::RenderParams a = s.params(v, 2), b = a;
    a.layers[0].color = render::ColorMode::Height;
    b.layers[0].color = render::ColorMode::Height;
    b.layers[0].cloud = &r2;
    b.layers[1].cloud = &g2;
    b.layers[2].cloud = &b2;
    b.up = UpAxis::NegY;
    const auto x = render::render(a), y = render::render(b);
    EXPECT_EQ(x.image.rgb, y.image.rgb) << render::to_string(v);
    EXPECT_DOUBLE_EQ(x.value_max, y.value_max);
  }
}

TEST(Render, PngIsWrittenAtomicallyAndBadInputIsRefused) {
  const Scene s;
  const render::RenderResult r = render::render(s.params(render::View::Top, 2));
  const auto dir = test::temp_dir();
  render::write_png(dir / "v.png", r.image);
  const std::string png = io::read_file(dir / "v.png");
  ASSERT_GT(png.size(), 100u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  io::write_file_atomic(dir / "in.ply", "ply");  // an input is never overwritten
  EXPECT_THROW(render::write_png(dir / "in.ply", r.image, {dir / "in.ply"}), Error);
  EXPECT_EQ(io::read_file(dir / "in.ply"), "ply");
  render::RenderParams p = s.params(render::View::Top, 1);
  p.layers[0].color = render::ColorMode::Attribute;
  p.layers[0].attribute = "nope";
  EXPECT_THROW(render::render(p), InputError);
  p = s.params(render::View::Top, 1);
  p.width = 8;
  EXPECT_THROW(render::render(p), ParameterError);
  EXPECT_THROW(render::render(render::RenderParams{}), ParameterError);
  EXPECT_THROW(render::view_from_string("iso"), ParameterError);
  EXPECT_EQ(render::parse_color("#102030"), (Rgb{16, 32, 48}));
  EXPECT_THROW(render::parse_color("#1020"), ParameterError);
}

// The CLI: two clouds, a fixed colour and height, --json; a missing attribute is exit 1, an
// unknown colour exit 2; the PNG is never written over an input.
TEST(Render, Cli) {
  const Scene s;
  const auto dir = test::temp_dir();
  io::write_cloud(dir / "r.ply", s.r);
  io::write_cloud(dir / "g.ply", s.g);
  const std::string a = (dir / "r.ply").string() + " " + (dir / "g.ply").string();
  std::string out;
  ASSERT_EQ(
      test::run_cli_merged(
          "render " + a + " --color red --view top --json -o " + (dir / "v.png").string(), &out),
      0)
      << out;
  EXPECT_NE(out.find("\"points_drawn\""), std::string::npos) << out;
  EXPECT_EQ(io::read_file(dir / "v.png").substr(1, 3), "PNG");
  EXPECT_EQ(test::run_cli_merged(
                "render " + a + " --color attribute:nope -o " + (dir / "w.png").string(), &out),
            1);
  EXPECT_NE(out.find("nope"), std::string::npos) << out;
  EXPECT_EQ(
      test::run_cli_merged("render " + a + " --color mauve -o " + (dir / "w.png").string(), &out),
      2);
  EXPECT_NE(test::run_cli_merged("render " + a + " -o " + (dir / "r.ply").string(), &out), 0);
  EXPECT_EQ(io::read_cloud(dir / "r.ply").cloud.size(), s.r.size());
}

// A layer drawn on top shows through the layer it is a subset of: every point of a subset of a
// plane, drawn in red over the whole plane (same positions, same depths) keeps its red pixel;
// without on_top, the plane drawn first wins the ties and no red is left.
TEST(Render, OnTopLayerShowsASubsetOverItsSuperset) {
  PointCloud plane, subset;
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) plane.positions.emplace_back(0.05f * i, 0.05f * j, 0.0f);
  for (std::size_t k = 0; k < plane.size(); k += 97) subset.positions.push_back(plane.positions[k]);
  auto red_pixels = [&](bool on_top) {
    render::RenderParams p;
    p.width = 500;
    p.height = 500;
    p.view = render::View::Top;
    p.layers = {{&plane, render::ColorMode::Fixed, "", {150, 150, 150}, 0, false},
                {&subset, render::ColorMode::Fixed, "", {220, 30, 30}, 0, on_top}};
    const render::RenderResult r = render::render(p);
    std::size_t n = 0;
    for (std::size_t i = 0; i + 2 < r.image.rgb.size(); i += 3)
      n += r.image.rgb[i] == 220 && r.image.rgb[i + 1] == 30 && r.image.rgb[i + 2] == 30;
    return n;
  };
  EXPECT_EQ(red_pixels(false), 0u);
  EXPECT_EQ(red_pixels(true), subset.size());
}

// The colour bar's title (word-wrapped), its ends (as short as needed) all lie inside the image,
// right of the map (but a word wider than the margin), and none overlaps the bar or another
// label: long titles, long numbers, small images.
TEST(Render, ColorBarTextFitsInsideTheImage) {
  for (const auto& label : {std::string("height (m)"), std::string("distance to reference (m)"),
                            std::string("observations"), std::string("")})
    for (const auto& [lo, hi] : {std::pair{8.618e-05, 0.655}, std::pair{-12345.6, 98765.4},
                                 std::pair{-0.581, 2.33}, std::pair{0.0, 0.0}})
      for (const int w : {400, 960, 1200}) {
        const int h = 300 * w / 400;
        const auto b = render::detail::color_bar_layout(w, h, label, lo, hi);
        SCOPED_TRACE(label + " " + std::to_string(lo) + " " + std::to_string(w));
        ASSERT_GE(b.labels.size(), 2u);
        for (std::size_t i = 0; i < b.labels.size(); ++i) {
          const auto& l = b.labels[i];
          EXPECT_EQ(l.width, render::detail::text_width(l.text));
          EXPECT_GE(l.x, 0) << l.text;
          if (l.width + 6 <= render::detail::kColorBarMargin) {  // else a word wider than it
            EXPECT_GE(l.x, w - render::detail::kColorBarMargin) << l.text;
          }
          EXPECT_LE(l.x + l.width, w) << l.text;
          EXPECT_GE(l.y, 0) << l.text;
          EXPECT_LE(l.y + render::detail::kTextHeight, h) << l.text;
          EXPECT_TRUE(l.x + l.width < b.x0 || l.y + render::detail::kTextHeight < b.y0 ||
                      l.y > b.y1)
              << l.text << " overlaps the bar";
          for (std::size_t k = 0; k < i; ++k) {
            const auto& o = b.labels[k];
            EXPECT_TRUE(l.x + l.width <= o.x || o.x + o.width <= l.x ||
                        l.y + render::detail::kTextHeight <= o.y ||
                        o.y + render::detail::kTextHeight <= l.y)
                << l.text << " overlaps " << o.text;
          }
        }
      }
  // The numbers keep three digits where they fit.
  const auto b = render::detail::color_bar_layout(960, 720, "height (m)", -0.581, 2.33);
  EXPECT_EQ(b.labels[b.labels.size() - 2].text, "2.33");
  EXPECT_EQ(b.labels.back().text, "-0.581");
}

// The view frames the map: a trajectory near it widens the view, one far past it (a KITTI loop
// beyond the mapped stretch) does not shrink the map, and is drawn faintly where it crosses.
TEST(Render, TheViewFramesTheMapNotAFarTrajectory) {
  const PointCloud c = box({0, 0, 0}, 1, 4);
  auto upp = [&](const Trajectory* t) {
    render::RenderParams p;
    p.width = 400;
    p.height = 300;
    p.view = render::View::Top;
    p.color_bar = false;
    p.layers = {{&c, render::ColorMode::Fixed, "", {150, 150, 150}, 0, false}};
    p.trajectory = t;
    return render::render(p);
  };
  Trajectory near_path, far_path;
  for (int i = 0; i <= 10; ++i) {
    near_path.positions.emplace_back(0.1 * i, 1.2, 0.5);  // within a quarter of the box's size
    far_path.positions.emplace_back(0.5 + 20.0 * i, 0.5, 0.5);  // 200 units long, leaving it
  }
  const double alone = upp(nullptr).units_per_pixel;
  EXPECT_GT(upp(&near_path).units_per_pixel, alone);  // the view grew to hold it
  const render::RenderResult far = upp(&far_path);
  EXPECT_DOUBLE_EQ(far.units_per_pixel, alone);
  // The far path's first segment leaves the box: drawn faintly, (20 + 3 * 255) / 4 per channel.
  const auto px = far.pixel_of({1.1, 0.5, 0.5});  // in the image, right of the box
  ASSERT_TRUE(px.has_value());
  const int x = static_cast<int>(std::floor(px->x())), y = static_cast<int>(std::floor(px->y()));
  ASSERT_TRUE(x >= 0 && x < 400 && y >= 0 && y < 300) << x << " " << y;
  EXPECT_EQ(far.image.at(x, y), (Rgb{196, 196, 196}));
}
