# One test binary per unit, named after it (STYLE.md 14). LABELS core = also run under qemu
# in the aarch64 CI job.
snomote_add_test(scheduler_test SOURCES core/scheduler_test.cpp DEPS snomote::core LABELS core)
snomote_add_test(config_test SOURCES core/config_test.cpp DEPS snomote::core snomote::tomlpp LABELS core)
snomote_add_test(nmea_real_logs_test SOURCES gps/nmea_real_logs_test.cpp DEPS snomote::gps)
snomote_add_test(nmea_parser_test SOURCES gps/nmea_parser_test.cpp DEPS snomote::gps LABELS core)
snomote_add_test(gps_receiver_test SOURCES gps/gps_receiver_test.cpp DEPS snomote::gps LABELS core)
snomote_add_test(termios_serial_port_test SOURCES gps/termios_serial_port_test.cpp DEPS snomote::gps)
