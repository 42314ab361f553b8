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

snomote_add_test(camera_model_test SOURCES slam/camera_model_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(inverse_depth_test SOURCES slam/inverse_depth_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(resample_test SOURCES slam/resample_test.cpp DEPS snomote::slam LABELS core)

snomote_add_test(landmark_pool_test SOURCES slam/landmark_pool_test.cpp DEPS snomote::slam LABELS core)
snomote_add_test(fast_slam_test SOURCES slam/fast_slam_test.cpp
                 DEPS snomote::slam snomote_test_support LABELS core)
target_include_directories(fast_slam_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

snomote_add_test(sim_terrain_test SOURCES sim/terrain_test.cpp DEPS snomote::sim)
snomote_add_test(sim_renderer_test SOURCES sim/renderer_test.cpp DEPS snomote::sim)
snomote_add_test(sim_rover_test SOURCES sim/rover_test.cpp DEPS snomote::sim)
snomote_add_test(sim_gps_test SOURCES sim/gps_test.cpp DEPS snomote::sim)
snomote_add_test(sim_lockstep_test SOURCES sim/lockstep_test.cpp DEPS snomote::sim)
snomote_add_test(feature_extractor_test SOURCES features/extractor_test.cpp DEPS snomote::features LABELS core)
