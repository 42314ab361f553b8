# Outputs as one object (Actuators), the loop watchdog, e-stop and status LED, and the
# failsafe reaction evaluator (pure).
snomote_add_module(failsafe
  SOURCES actuators.cpp watchdog.cpp estop.cpp failsafe.cpp
  PUBLIC_DEPS snomote::core snomote::motor Threads::Threads
  PRIVATE_DEPS snomote::pwm snomote::gpio)
