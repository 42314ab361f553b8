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

# Smoke run of the mission bench (the daemon's loop against the simulator): its JSON line
# carries the localizer's position and attitude errors (branch rate12: yaw, roll, pitch RMS).
if(SNOMOTE_BUILD_TESTS)
  add_test(NAME bench_mission_smoke
           COMMAND snomote-bench mission --max-s 4 --features on
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(bench_mission_smoke PROPERTIES
    PASS_REGULAR_EXPRESSION "\"position_rmse_m\": [0-9.e+-]+, \"roll_rms_deg\": [0-9.e+-]+, \"pitch_rms_deg\": [0-9.e+-]+, \"yaw_rms_deg\": [0-9.e+-]+, \"in95_frac\": [0-9.e+-]+.*\"slam_frames\": [1-9][0-9]*.*\"mean_frame_ess\": [0-9.e+-]+.*\"slope_maps\": [1-9][0-9]*, \"slope_control_ticks\": [0-9]+, \"mean_slope_age_s\": [0-9.e+-]+")
endif()
