// Overlays of a render (trajectory, colour bar, scale bar, text) and the PNG writer.
#include "overlay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_easy_font.h>
#include <stb_image_write.h>

namespace slampost::render {

namespace detail {

void fill(Image& im, int x0, int y0, int x1, int y1, Rgb c) {
  for (int y = std::max(0, std::min(y0, y1)); y <= std::min(im.height - 1, std::max(y0, y1)); ++y)
    for (int x = std::max(0, std::min(x0, x1)); x <= std::min(im.width - 1, std::max(x0, x1));
         ++x) {
      const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) +
                             static_cast<std::size_t>(x)) *
                            3;
      im.rgb[i] = c[0];
      im.rgb[i + 1] = c[1];
      im.rgb[i + 2] = c[2];
    }
}

void text(Image& im, int x, int y, const std::string& s, Rgb c) {
  std::vector<char> buf(s.size() * 300 + 64);
  std::string copy = s;
  const int quads =
      stb_easy_font_print(0, 0, copy.data(), nullptr, buf.data(), static_cast<int>(buf.size()));
  const float* v = reinterpret_cast<const float*>(buf.data());
  for (int q = 0; q < quads; ++q) {
    const float* a = v + q * 16;  // 4 vertices of (x, y, z, colour): 4 floats each
    fill(im, x + static_cast<int>(a[0] * 2), y + static_cast<int>(a[1] * 2),
         x + static_cast<int>(a[8] * 2) - 1, y + static_cast<int>(a[9] * 2) - 1, c);
  }
}

namespace {

void line(Image& im, double x0, double y0, double x1, double y1, Rgb c) {
  const double len = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
  const int steps = static_cast<int>(std::min(len, 1e5)) + 1;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const int x = static_cast<int>(std::floor(x0 + t * (x1 - x0)));
    const int y = static_cast<int>(std::floor(y0 + t * (y1 - y0)));
    fill(im, x, y, x + 1, y + 1, c);
  }
}

std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

}  // namespace

void draw_trajectory(RenderResult& r, const Trajectory& t, Rgb c, Rgb background,
                     const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  Rgb faint;
  for (int k = 0; k < 3; ++k)
    faint[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(
        (c[static_cast<std::size_t>(k)] + 3 * background[static_cast<std::size_t>(k)]) / 4);
  auto inside = [&](const Eigen::Vector3d& q) {
    return (q.array() >= lo.array()).all() && (q.array() <= hi.array()).all();
  };
  for (std::size_t i = 1; i < t.size(); ++i) {
    const auto a = r.pixel_of(t.positions[i - 1]), b = r.pixel_of(t.positions[i]);
    if (!a || !b) continue;
    const bool near = inside(t.positions[i - 1]) && inside(t.positions[i]);
    line(r.image, a->x(), a->y(), b->x(), b->y(), near ? c : faint);
  }
}

int text_width(const std::string& s) {
  std::string copy = s;
  return 2 * stb_easy_font_width(copy.data());
}

namespace {

/// `v` in as few significant digits as fit `avail` pixels ("%.3g", then "%.2g", "%.1g").
std::string fitting_number(double v, int avail) {
  std::string out;
  for (const char* f : {"%.3g", "%.2g", "%.1g"}) {
    char b[32];
    std::snprintf(b, sizeof b, f, v);
    out = b;
    if (text_width(out) <= avail) break;
  }
  return out;
}

/// `s` split at spaces into lines of at most `avail` pixels (a longer word is a line alone).
std::vector<std::string> wrap(const std::string& s, int avail) {
  std::vector<std::string> lines;
  std::string line, word;
  auto flush_word = [&] {
    if (word.empty()) return;
    if (!line.empty() && text_width(line + " " + word) > avail) {
      lines.push_back(line);
      line.clear();
    }
    line = line.empty() ? word : line + " " + word;
    word.clear();
  };
  for (char c : s) {
    if (c == ' ')
      flush_word();
    else
      word += c;
  }
  flush_word();
  if (!line.empty()) lines.push_back(line);
  return lines;
}

}  // namespace

ColorBarLayout color_bar_layout(int width, int height, const std::string& label, double vmin,
                                double vmax) {
  ColorBarLayout b;
  const int pad = 6;
  b.x1 = width - 8;
  b.x0 = b.x1 - 14;
  b.y0 = height / 5;
  b.y1 = height - height / 5;
  const int column = width - kColorBarMargin;  // the margin's left edge
  const std::vector<std::string> title = wrap(label, width - pad - column);
  const int step = kTextHeight + 2, n = static_cast<int>(title.size());
  // The title's lines end above the high end's number; the bar moves down when they need room.
  b.y0 = std::max(b.y0, n * step + kTextHeight / 2 + pad);
  for (int i = 0; i < n; ++i) {
    const int w = text_width(title[static_cast<std::size_t>(i)]);
    const int y = b.y0 - kTextHeight / 2 - pad - (n - i) * step;
    b.labels.push_back({title[static_cast<std::size_t>(i)], width - pad - w, y, w});
  }
  for (const auto& [v, y] : {std::pair{vmax, b.y0}, std::pair{vmin, b.y1}}) {
    const std::string t = fitting_number(v, b.x0 - pad - column);
    const int w = text_width(t);
    b.labels.push_back({t, b.x0 - pad - w, y - kTextHeight / 2, w});
  }
  return b;
}

void draw_color_bar(RenderResult& r, const std::string& label) {
  Image& im = r.image;
  const ColorBarLayout b = color_bar_layout(im.width, im.height, label, r.value_min, r.value_max);
  for (int y = b.y0; y <= b.y1; ++y)
    fill(im, b.x0, y, b.x1, y, color_map(static_cast<double>(b.y1 - y) / std::max(1, b.y1 - b.y0)));
  const Rgb ink{30, 30, 30};
  for (const Label& l : b.labels) text(im, l.x, l.y, l.text, ink);
}

void draw_scale_bar(RenderResult& r, const std::string& units) {
  Image& im = r.image;
  const double target = 0.2 * im.width * r.units_per_pixel;
  const double p10 = std::pow(10.0, std::floor(std::log10(target)));
  double len = p10;
  for (double m : {2.0, 5.0})
    if (m * p10 <= target) len = m * p10;
  const int px = static_cast<int>(std::lround(len / r.units_per_pixel));
  const int x0 = 20, y = im.height - 24;
  const Rgb ink{30, 30, 30};
  fill(im, x0, y, x0 + px, y + 3, ink);
  fill(im, x0, y - 6, x0 + 1, y + 3, ink);
  fill(im, x0 + px - 1, y - 6, x0 + px, y + 3, ink);
  text(im, x0, y - 24, number(len) + " " + units, ink);
}

}  // namespace detail

namespace {
/// stb_image_write's deflate effort (its default is 8): level 4 writes a render several times
/// faster for files a few percent larger. Set once, before main, in the one copy of stb that
/// slampost compiles.
const int kPngLevel = (stbi_write_png_compression_level = 4);
}  // namespace

std::string encode_png(const Image& image) {
  (void)kPngLevel;
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw ParameterError("encode_png: the image's size does not match its pixels");
  std::string data;
  auto append = [](void* ctx, void* bytes, int n) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(bytes),
                                           static_cast<std::size_t>(n));
  };
  if (!stbi_write_png_to_func(append, &data, image.width, image.height, 3, image.rgb.data(),
                              image.width * 3))
    throw InputError("cannot encode the PNG");
  return data;
}

void write_png(const std::filesystem::path& path, const Image& image,
               const std::vector<std::filesystem::path>& inputs) {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, encode_png(image));
}

}  // namespace slampost::render
