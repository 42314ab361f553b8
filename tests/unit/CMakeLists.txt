# One test binary per unit, named after it (STYLE.md 14). LABELS core = also run under qemu
# in the aarch64 CI job.
snomote_add_test(scheduler_test SOURCES core/scheduler_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(log_test SOURCES core/log_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(config_test SOURCES core/config_test.cpp DEPS snomote::core snomote::tomlpp LABELS core)

add_library(snomote_test_support STATIC support/alloc_counter.cpp)
target_include_directories(snomote_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

snomote_add_test(no_alloc_test SOURCES daemon/no_alloc_test.cpp
                 DEPS snomote::daemon snomote_test_support)
snomote_add_test(daemon_process_test SOURCES daemon/daemon_process_test.cpp DEPS snomote::core)
add_dependencies(daemon_process_test snomoted)
snomote_add_test(mission_test SOURCES mission/mission_test.cpp DEPS snomote::mission LABELS core)
snomote_add_test(nmea_real_logs_test SOURCES gps/nmea_real_logs_test.cpp DEPS snomote::gps)
snomote_add_test(nmea_parser_test SOURCES gps/nmea_parser_test.cpp DEPS snomote::gps LABELS core)
snomote_add_test(gps_receiver_test SOURCES gps/gps_receiver_test.cpp DEPS snomote::gps LABELS core)
snomote_add_test(termios_serial_port_test SOURCES gps/termios_serial_port_test.cpp DEPS snomote::gps)
snomote_add_test(transfer_test SOURCES weather/transfer_test.cpp DEPS snomote::weather LABELS core)
snomote_add_test(sysfs_pwm_test SOURCES drivers/sysfs_pwm_test.cpp DEPS snomote::pwm LABELS core)
snomote_add_test(gpiod_line_test SOURCES drivers/gpiod_line_test.cpp DEPS snomote::gpio PkgConfig::LIBGPIOD)
snomote_add_test(hbridge_motor_test SOURCES drivers/hbridge_motor_test.cpp DEPS snomote::motor LABELS core)
snomote_add_test(steering_servo_test SOURCES drivers/steering_servo_test.cpp DEPS snomote::motor LABELS core)
snomote_add_test(iio_adc_test SOURCES drivers/iio_adc_test.cpp DEPS snomote::adc LABELS core)
snomote_add_test(socket_can_test SOURCES drivers/socket_can_test.cpp DEPS snomote::can LABELS core)
snomote_add_test(watchdog_test SOURCES drivers/watchdog_test.cpp DEPS snomote::failsafe LABELS core)
snomote_add_test(estop_test SOURCES drivers/estop_test.cpp DEPS snomote::failsafe LABELS core)
snomote_add_test(failsafe_test SOURCES drivers/failsafe_test.cpp DEPS snomote::failsafe LABELS core)
snomote_add_test(actuators_test SOURCES drivers/actuators_test.cpp DEPS snomote::failsafe LABELS core)
snomote_add_test(safe_stop_test SOURCES daemon/safe_stop_test.cpp DEPS snomote::core)
add_dependencies(safe_stop_test snomoted)
snomote_add_test(enhance_test SOURCES vision/enhance_test.cpp DEPS snomote::vision snomote::core)
snomote_add_test(horizon_test SOURCES vision/horizon_test.cpp DEPS snomote::vision snomote::core)
snomote_add_test(horizon_cues_test SOURCES vision/horizon_cues_test.cpp DEPS snomote::vision)
snomote_add_test(terrain_horizon_test SOURCES vision/terrain_horizon_test.cpp DEPS snomote::vision snomote::core)
snomote_add_test(baselines_test SOURCES vision/baselines_test.cpp DEPS snomote::vision)
snomote_add_test(skyline_compass_test SOURCES vision/skyline_compass_test.cpp DEPS snomote::vision snomote_test_support)
snomote_add_test(edge_front_test SOURCES vision/edge_front_test.cpp DEPS snomote::vision)
# The front end's header is private to the module.
target_include_directories(edge_front_test PRIVATE ${PROJECT_SOURCE_DIR}/src/vision)

snomote_add_test(camera_model_test SOURCES slam/camera_model_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(inverse_depth_test SOURCES slam/inverse_depth_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(resample_test SOURCES slam/resample_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(visual_odometry_test SOURCES slam/visual_odometry_test.cpp
                 DEPS snomote::slam snomote_test_support LABELS core)

snomote_add_test(landmark_pool_test SOURCES slam/landmark_pool_test.cpp DEPS snomote::slam LABELS core)
# Not labelled core: under qemu-aarch64 LandmarkEkfConvergesFromKnownStraightPath created a
# second landmark at one step. Its landmark then sat exactly 3 sigma (the gate) from its
# ground-plane prior, so 13 of 300 pixel-noise draws failed on x86-64 too; it now sits at 0.75
# sigma (0 of 300 fail). Put it back on the core label after one passing qemu run.
snomote_add_test(fast_slam_test SOURCES slam/fast_slam_test.cpp
                 DEPS snomote::slam snomote_test_support)
target_include_directories(fast_slam_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

snomote_add_test(dense_slope_test SOURCES slope/dense_slope_test.cpp DEPS snomote::slope snomote::core)
snomote_add_test(sparse_slope_test SOURCES slope/sparse_slope_test.cpp DEPS snomote::slope)
snomote_add_test(arbiter_test SOURCES control/arbiter_test.cpp DEPS snomote::control)
snomote_add_test(vehicle_test SOURCES control/vehicle_test.cpp DEPS snomote::control)
snomote_add_test(slope_avoidance_test SOURCES control/slope_avoidance_test.cpp DEPS snomote::control)
snomote_add_test(controller_test SOURCES control/controller_test.cpp DEPS snomote::control snomote::slope snomote::core)
snomote_add_test(sim_terrain_test SOURCES sim/terrain_test.cpp DEPS snomote::sim)
snomote_add_test(sim_renderer_test SOURCES sim/renderer_test.cpp DEPS snomote::sim)
snomote_add_test(sim_rover_test SOURCES sim/rover_test.cpp DEPS snomote::sim)
snomote_add_test(sim_gps_test SOURCES sim/gps_test.cpp DEPS snomote::sim)
snomote_add_test(sim_lockstep_test SOURCES sim/lockstep_test.cpp DEPS snomote::sim)
snomote_add_test(actuate_test SOURCES daemon/actuate_test.cpp DEPS snomote::daemon LABELS core)
snomote_add_test(actuate_alloc_test SOURCES daemon/actuate_alloc_test.cpp DEPS snomote::daemon snomote::pwm LABELS core)
snomote_add_test(horizon_alloc_test SOURCES vision/horizon_alloc_test.cpp
                 DEPS snomote::vision snomote_test_support)
snomote_add_test(image_folder_camera_test SOURCES capture/image_folder_camera_test.cpp DEPS snomote::capture)
snomote_add_test(mjpeg_stream_test SOURCES capture/mjpeg_stream_test.cpp DEPS snomote::capture Threads::Threads)
snomote_add_test(v4l2_camera_test SOURCES v4l2/v4l2_camera_test.cpp DEPS snomote::v4l2)

snomote_add_test(science_log_test SOURCES record/science_log_test.cpp
                 DEPS snomote::record snomote_test_support LABELS core)
snomote_add_test(power_cut_test SOURCES record/power_cut_test.cpp DEPS snomote::record)
snomote_add_test(track_writer_test SOURCES record/track_writer_test.cpp DEPS snomote::record)
snomote_add_test(recorder_test SOURCES record/recorder_test.cpp
                 DEPS snomote::record snomote::opencv snomote_test_support)
snomote_add_test(sim_world_test SOURCES sim/world_test.cpp DEPS snomote::sim)
snomote_add_test(sim_scenario_test SOURCES sim/scenario_test.cpp DEPS snomote::sim)
snomote_add_test(feature_extractor_test SOURCES features/extractor_test.cpp DEPS snomote::features LABELS core)
snomote_add_test(vision_stage_test SOURCES daemon/vision_stage_test.cpp DEPS snomote::daemon snomote::vision snomote::slope
                 LABELS core)
snomote_add_test(corner_extractor_test SOURCES features/corner_extractor_test.cpp
  DEPS snomote::features snomote_test_support LABELS core)
snomote_add_test(level_corners_test SOURCES features/level_corners_test.cpp
  DEPS snomote::features snomote::slam snomote_test_support LABELS core)
snomote_add_test(corner_tracker_test SOURCES features/corner_tracker_test.cpp
  DEPS snomote::features snomote::slam snomote_test_support LABELS core)
snomote_add_test(feature_matching_test SOURCES features/matching_test.cpp DEPS snomote::features LABELS core)
snomote_add_test(mission_run_test SOURCES daemon/mission_run_test.cpp DEPS snomote::daemon snomote::sim)
snomote_add_test(replay_test SOURCES daemon/replay_test.cpp DEPS snomote::daemon snomote::opencv)
# Hardware in the loop: snomote-sim serve + the real snomoted (about 20-30 s).
snomote_add_test(hil_test SOURCES sim/hil_test.cpp DEPS snomote::capture snomote::core)
target_include_directories(hil_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(hil_test snomoted snomote-sim)
snomote_add_test(replay_run_test SOURCES daemon/replay_run_test.cpp DEPS snomote::geographiclib)
target_include_directories(replay_run_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(replay_run_test snomoted snomote-sim)

# The operator's view (src/web): the server alone, inside the daemon, and end to end in
# headless Chromium (skips when chromium is not installed).
snomote_add_test(web_security_test SOURCES web/security_test.cpp DEPS snomote::web LABELS core)
snomote_add_test(web_server_test SOURCES web/server_test.cpp
                 DEPS snomote::web snomote::json PkgConfig::CPPHTTPLIB snomote_test_support Threads::Threads)
snomote_add_test(web_daemon_test SOURCES web/daemon_web_test.cpp
                 DEPS snomote::daemon snomote::json snomote::opencv PkgConfig::CPPHTTPLIB snomote_test_support)
snomote_add_test(operator_view_e2e_test SOURCES web/operator_view_e2e_test.cpp
                 DEPS snomote::opencv PkgConfig::CPPHTTPLIB Threads::Threads)
add_dependencies(operator_view_e2e_test snomoted)
