# One test binary per unit, named after it (STYLE.md 14). LABELS core = also run under qemu
# in the aarch64 CI job.
snomote_add_test(scheduler_test SOURCES core/scheduler_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(config_test SOURCES core/config_test.cpp DEPS snomote::core snomote::tomlpp LABELS core)
snomote_add_test(dense_slope_test SOURCES slope/dense_slope_test.cpp DEPS snomote::slope snomote::core)
snomote_add_test(sparse_slope_test SOURCES slope/sparse_slope_test.cpp DEPS snomote::slope)
snomote_add_test(arbiter_test SOURCES control/arbiter_test.cpp DEPS snomote::control)
snomote_add_test(vehicle_test SOURCES control/vehicle_test.cpp DEPS snomote::control)
snomote_add_test(slope_avoidance_test SOURCES control/slope_avoidance_test.cpp DEPS snomote::control)
snomote_add_test(controller_test SOURCES control/controller_test.cpp DEPS snomote::control snomote::slope snomote::core)
