# V4L2 camera behind hal::Camera (mmap streaming; /dev/videoN).
snomote_add_module(v4l2
  SOURCES v4l2_camera.cpp
  PUBLIC_DEPS snomote::core snomote::opencv)
