#pragma once
// Internal to src/render: what is drawn over the splats (overlay.cpp).
#include <string>
#include <vector>

#include "slampost/core/trajectory.hpp"
#include "slampost/render/render.hpp"

namespace slampost::render::detail {

/// Filled rectangle [x0, x1] x [y0, y1], clipped.
void fill(Image& im, int x0, int y0, int x1, int y1, Rgb c);
/// Text (stb_easy_font, scaled 2x) with its top-left corner at (x, y).
void text(Image& im, int x, int y, const std::string& s, Rgb c);
/// The trajectory as a 2-pixel polyline (segments behind a perspective camera left out); a
/// segment with an end outside the box [lo, hi] is drawn faintly (`c` a quarter, the
/// background three quarters).
void draw_trajectory(RenderResult& r, const Trajectory& t, Rgb c, Rgb background,
                     const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
/// Width in pixels of `s` as text() draws it.
int text_width(const std::string& s);
/// Height in pixels of one line of text() (stb_easy_font's 9 rows, descenders included, 2x).
inline constexpr int kTextHeight = 18;

/// One piece of text at its top-left corner.
struct Label {
  std::string text;
  int x = 0, y = 0, width = 0;
};
/// Where draw_color_bar puts the bar ([x0, x1] x [y0, y1]) and its text, in the right-hand
/// kColorBarMargin pixels of a `width` x `height` image: the range's ends (as short as needed to
/// fit, "%.3g" down to "%.1g") left of the bar's ends, the label word-wrapped above it, every
/// piece right-aligned and inside the image whenever the label's longest word fits the margin.
struct ColorBarLayout {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::vector<Label> labels;  ///< the title's lines, then the high end, then the low end
};
inline constexpr int kColorBarMargin = 110;
ColorBarLayout color_bar_layout(int width, int height, const std::string& label, double vmin,
                                double vmax);
/// A vertical colour bar at the right edge with the range's ends and a label (color_bar_layout).
void draw_color_bar(RenderResult& r, const std::string& label);
/// A bar of a round length (1, 2 or 5 x 10^k units) at the bottom left, labelled.
void draw_scale_bar(RenderResult& r, const std::string& units);

}  // namespace slampost::render::detail
