# Linux implementations of the hardware interfaces in include/snomote/hal/.
add_subdirectory(v4l2)
