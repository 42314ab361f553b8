snomote_add_module(pwm SOURCES sysfs_pwm.cpp PUBLIC_DEPS snomote::core)
