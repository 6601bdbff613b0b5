add_executable(slampost main.cpp cli_common.cpp stage_options.cpp cmd_info.cpp cmd_convert.cpp cmd_generate.cpp
  cmd_filter.cpp cmd_align.cpp cmd_eval.cpp cmd_upsample.cpp cmd_simulate.cpp cmd_process.cpp
  cmd_sweep.cpp cmd_render.cpp cmd_grid.cpp cmd_report.cpp cmd_mesh.cpp)
target_link_libraries(slampost PRIVATE slampost::slampost CLI11::CLI11 nlohmann_json::nlohmann_json)
slampost_warnings(slampost)
slampost_unity(slampost 8)
