#pragma once
// Internal to src/render: what is drawn over the splats (overlay.cpp).
#include <string>

#include "slampost/core/trajectory.hpp"
#include "slampost/render/render.hpp"

namespace slampost::render::detail {

/// Filled rectangle [x0, x1] x [y0, y1], clipped.
void fill(Image& im, int x0, int y0, int x1, int y1, Rgb c);
/// Text (stb_easy_font, scaled 2x) with its top-left corner at (x, y).
void text(Image& im, int x, int y, const std::string& s, Rgb c);
/// The trajectory as a 2-pixel polyline (segments behind a perspective camera left out).
void draw_trajectory(RenderResult& r, const Trajectory& t, Rgb c);
/// A vertical colour bar at the right edge with the range's ends and a label.
void draw_color_bar(RenderResult& r, const std::string& label);
/// A bar of a round length (1, 2 or 5 x 10^k units) at the bottom left, labelled.
void draw_scale_bar(RenderResult& r, const std::string& units);

}  // namespace slampost::render::detail
