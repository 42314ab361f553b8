# One test binary per unit, named after it (STYLE.md 14). LABELS core = also run under qemu
# in the aarch64 CI job.
snomote_add_test(scheduler_test SOURCES core/scheduler_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(config_test SOURCES core/config_test.cpp DEPS snomote::core snomote::tomlpp LABELS core)
snomote_add_test(sim_terrain_test SOURCES sim/terrain_test.cpp DEPS snomote::sim)
snomote_add_test(sim_renderer_test SOURCES sim/renderer_test.cpp DEPS snomote::sim)
snomote_add_test(sim_rover_test SOURCES sim/rover_test.cpp DEPS snomote::sim)
snomote_add_test(sim_gps_test SOURCES sim/gps_test.cpp DEPS snomote::sim)
snomote_add_test(sim_lockstep_test SOURCES sim/lockstep_test.cpp DEPS snomote::sim)
snomote_add_test(sim_world_test SOURCES sim/world_test.cpp DEPS snomote::sim)
