// The registry: one line per stage type, in documentation order (filters first, then
// upsamplers). Each names the function, in src/pipeline/stages/<name>.cpp, that defines the
// stage: its parameters, runner, sweep labels and cost (docs/DESIGN.md, "Adding a stage").
// (No include guard: stage_defs.hpp and stage.cpp include it with their own SLAMPOST_STAGE.)
SLAMPOST_STAGE(statistical)
SLAMPOST_STAGE(radius)
SLAMPOST_STAGE(trajectory_distance)
SLAMPOST_STAGE(observations)
SLAMPOST_STAGE(viewing_distance)
SLAMPOST_STAGE(visibility)
SLAMPOST_STAGE(trajectory_clearance)
SLAMPOST_STAGE(mls_smoothing)
SLAMPOST_STAGE(sample_local_plane)
SLAMPOST_STAGE(random_uniform_density)
SLAMPOST_STAGE(voxel_grid_dilation)
SLAMPOST_STAGE(surface)
SLAMPOST_STAGE(ray_mesh)
