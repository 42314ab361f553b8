# Linux implementations of the hardware interfaces in include/snomote/hal/.
