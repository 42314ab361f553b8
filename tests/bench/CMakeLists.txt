# snomote-bench: one program, a subcommand per benchmark, one JSON object per line
# (../shared/BENCH.md).
add_executable(snomote-bench main.cpp json.cpp bench_scheduler.cpp bench_nmea.cpp
               bench_horizon.cpp bench_render.cpp bench_slope.cpp bench_control.cpp
               bench_slam.cpp bench_mission.cpp bench_features.cpp set_options.cpp)
target_include_directories(snomote-bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(snomote-bench PRIVATE snomote::core snomote::gps snomote::vision snomote::sim
                      snomote::slope snomote::control snomote::slam snomote::features
                      snomote::daemon snomote_warnings)
target_compile_definitions(snomote-bench PRIVATE
  SNOMOTE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SNOMOTE_SHARED_DATA_DIR="${SNOMOTE_SHARED_DATA_DIR}")
