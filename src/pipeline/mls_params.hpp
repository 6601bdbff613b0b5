#pragma once
// Internal to src/pipeline: the MLS parameters of a sweep upsampling setting (UpsampleSetting).
// The pipeline's stages use pipeline::mls_params (stage.hpp); this goes when the sweep runs
// through the stage engine.
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::pipeline::detail {

/// Only the lengths the method uses are resolved (so an Nx length computes the spacing only
/// when it matters). Guard rails, limits and the thread count are left to the caller.
template <class Stage, class Resolve>
upsample::MlsParams mls_params(const Stage& u, Resolve&& resolve) {
  upsample::MlsParams p;
  p.method = u.method;
  p.search_radius = resolve(u.search_radius);
  p.order = u.order;
  p.projection = u.projection;
  if (u.method == upsample::Method::SampleLocalPlane) {
    p.upsampling_radius = resolve(u.upsampling_radius);
    p.upsampling_step = resolve(u.step);
  }
  if (u.method == upsample::Method::RandomUniformDensity) p.point_density = u.density;
  if (u.method == upsample::Method::VoxelGridDilation) {
    p.voxel_size = resolve(u.voxel_size);
    p.dilation_iterations = u.iterations;
  }
  p.seed = u.seed;
  return p;
}

}  // namespace slampost::pipeline::detail
