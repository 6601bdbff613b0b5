// The sweep's per-dataset plot: a simple raster line chart written with stb_image_write.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/pipeline/sweep.hpp"

#include "slampost/render/render.hpp"

#ifdef SLAMPOST_HAVE_STB
#include <stb_easy_font.h>
#endif

namespace slampost::pipeline {

#ifdef SLAMPOST_HAVE_STB
namespace {

struct Image {
  int w, h;
  std::vector<std::uint8_t> px;
  Image(int w_, int h_) : w(w_), h(h_), px(static_cast<std::size_t>(w_ * h_ * 3), 255) {}
  void set(int x, int y, std::array<std::uint8_t, 3> c) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    const std::size_t i =
        (static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) *
        3;
    px[i] = c[0], px[i + 1] = c[1], px[i + 2] = c[2];
  }
  void rect(int x0, int y0, int x1, int y1, std::array<std::uint8_t, 3> c) {
    for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y)
      for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, c);
  }
  void line(double x0, double y0, double x1, double y1, std::array<std::uint8_t, 3> c, int t) {
    const int steps = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int i = 0; i <= steps; ++i) {
      const double f = static_cast<double>(i) / steps;
      const int x = static_cast<int>(std::lround(x0 + f * (x1 - x0)));
      const int y = static_cast<int>(std::lround(y0 + f * (y1 - y0)));
      rect(x - t / 2, y - t / 2, x + (t - 1) / 2, y + (t - 1) / 2, c);
    }
  }
  /// Text with stb_easy_font (quads), scaled by `s`; (x, y) = top left.
  void text(int x, int y, const std::string& s, int scale, std::array<std::uint8_t, 3> c) {
    std::vector<char> buf(s.size() * 2000 + 2000);  // up to ~30 quads of 64 bytes a glyph
    char* str = const_cast<char*>(s.c_str());
    const int quads =
        stb_easy_font_print(0, 0, str, nullptr, buf.data(), static_cast<int>(buf.size()));
    const float* v = reinterpret_cast<const float*>(buf.data());
    for (int q = 0; q < quads; ++q) {
      const float* a = v + q * 16;  // 4 vertices of (x, y, z, color) = 4 floats each
      const float qx0 = a[0], qy0 = a[1], qx1 = a[8], qy1 = a[9];
      rect(x + static_cast<int>(qx0 * scale), y + static_cast<int>(qy0 * scale),
           x + static_cast<int>(qx1 * scale) - 1, y + static_cast<int>(qy1 * scale) - 1, c);
    }
  }
  static int text_width(const std::string& s, int scale) {
    return stb_easy_font_width(const_cast<char*>(s.c_str())) * scale;
  }
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace
#endif

void write_deviation_plot(const std::filesystem::path& path, const SweepSummary& s,
                          const std::string& title) {
#ifndef SLAMPOST_HAVE_STB
  (void)path, (void)s, (void)title;
  throw ParameterError("this slampost was built without stb (libstb-dev): no PNG plots");
#else
  if (s.per_dataset.empty())
    throw ParameterError("plot: no dataset has both a raw-map and a best-combination row");
  const int W = 1200, H = 600, L = 90, R = 30, T = 90, B = 80;
  Image im(W, H);
  const std::size_t n = s.per_dataset.size();
  double ymax = 0;
  for (const auto& p : s.per_dataset) ymax = std::max({ymax, p.raw_deviation, p.best_deviation});
  // A round axis maximum and tick step.
  const double raw_step = ymax / 5;
  const double mag = std::pow(10.0, std::floor(std::log10(std::max(raw_step, 1e-12))));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * mag >= raw_step) {
      step = m * mag;
      break;
    }
  const double top = std::max(step, std::ceil(ymax / step) * step);
  auto X = [&](double i) {
    return L + (n > 1 ? i / static_cast<double>(n - 1) : 0.5) * (W - L - R);
  };
  auto Y = [&](double v) { return H - B - v / top * (H - T - B); };
  const std::array<std::uint8_t, 3> black{0, 0, 0}, grey{215, 215, 215}, red{200, 40, 40},
      blue{30, 80, 200};
  for (double v = 0; v <= top + 1e-12; v += step) {
    im.line(L, Y(v), W - R, Y(v), grey, 1);
    const std::string lab = fmt(step < 0.1 ? "%.3f" : "%.2f", v);
    im.text(L - 10 - Image::text_width(lab, 2), static_cast<int>(Y(v)) - 7, lab, 2, black);
  }
  im.line(L, T, L, H - B, black, 2);
  im.line(L, H - B, W - R, H - B, black, 2);
  const std::size_t every = n <= 20 ? 1 : n <= 60 ? 5 : 10;
  for (std::size_t i = 0; i < n; i += every) {
    im.line(X(static_cast<double>(i)), H - B, X(static_cast<double>(i)), H - B + 6, black, 1);
    const std::string lab = std::to_string(i);
    im.text(static_cast<int>(X(static_cast<double>(i))) - Image::text_width(lab, 2) / 2, H - B + 10,
            lab, 2, black);
  }
  im.text(W / 2 - Image::text_width("dataset (segment) index", 2) / 2, H - 35,
          "dataset (segment) index", 2, black);
  im.text(8, T - 40, "deviation %", 2, black);
  im.text(W / 2 - Image::text_width(title, 2) / 2, 12, title, 2, black);
  auto series = [&](auto get, std::array<std::uint8_t, 3> c) {
    for (std::size_t i = 0; i < n; ++i) {
      const double x = X(static_cast<double>(i)), y = Y(get(s.per_dataset[i]));
      if (i > 0) im.line(X(static_cast<double>(i - 1)), Y(get(s.per_dataset[i - 1])), x, y, c, 2);
      im.rect(static_cast<int>(x) - 3, static_cast<int>(y) - 3, static_cast<int>(x) + 3,
              static_cast<int>(y) + 3, c);
    }
  };
  series([](const SweepSummary::PerDataset& p) { return p.raw_deviation; }, red);
  series([](const SweepSummary::PerDataset& p) { return p.best_deviation; }, blue);
  // Legend.
  im.rect(W - R - 330, T - 37, W - R - 310, T - 27, red);
  im.text(W - R - 300, T - 40, "raw map", 2, black);
  im.rect(W - R - 190, T - 37, W - R - 170, T - 27, blue);
  im.text(W - R - 160, T - 40, "processed", 2, black);
  render::Image png;
  png.width = W;
  png.height = H;
  png.rgb = std::move(im.px);
  render::write_png(path, png);  // atomic: a temporary file beside the target, renamed
#endif
}

}  // namespace slampost::pipeline
