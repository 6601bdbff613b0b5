add_executable(slampost main.cpp cli_common.cpp cmd_upsample.cpp cmd_simulate.cpp cmd_process.cpp)
target_link_libraries(slampost PRIVATE slampost::core CLI11::CLI11 nlohmann_json::nlohmann_json)
slampost_warnings(slampost)
