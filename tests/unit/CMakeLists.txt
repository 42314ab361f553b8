# One test binary per unit, named after it (STYLE.md 14). LABELS core = also run under qemu
# in the aarch64 CI job.
snomote_add_test(scheduler_test SOURCES core/scheduler_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(config_test SOURCES core/config_test.cpp DEPS snomote::core snomote::tomlpp LABELS core)
snomote_add_test(enhance_test SOURCES vision/enhance_test.cpp DEPS snomote::vision snomote::core)
snomote_add_test(horizon_test SOURCES vision/horizon_test.cpp DEPS snomote::vision snomote::core)
snomote_add_test(horizon_cues_test SOURCES vision/horizon_cues_test.cpp DEPS snomote::vision)
snomote_add_test(baselines_test SOURCES vision/baselines_test.cpp DEPS snomote::vision)
snomote_add_test(horizon_alloc_test SOURCES vision/horizon_alloc_test.cpp DEPS snomote::vision)
snomote_add_test(image_folder_camera_test SOURCES capture/image_folder_camera_test.cpp DEPS snomote::capture)
snomote_add_test(mjpeg_stream_test SOURCES capture/mjpeg_stream_test.cpp DEPS snomote::capture Threads::Threads)
snomote_add_test(v4l2_camera_test SOURCES v4l2/v4l2_camera_test.cpp DEPS snomote::v4l2)
