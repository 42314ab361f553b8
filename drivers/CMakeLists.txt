# Linux implementations of the hardware interfaces in include/snomote/hal/.
add_subdirectory(gps)
add_subdirectory(pwm)
add_subdirectory(gpio)
add_subdirectory(motor)
add_subdirectory(adc)
add_subdirectory(can)
add_subdirectory(failsafe)
add_subdirectory(v4l2)
