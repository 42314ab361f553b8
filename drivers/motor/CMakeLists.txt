# Drive motor and steering servo logic on the hal interfaces (no OS access of their own).
snomote_add_module(motor SOURCES hbridge_motor.cpp steering_servo.cpp PUBLIC_DEPS snomote::core)
