# Camera sources behind hal::Camera: image-folder replay and MJPEG over HTTP (sockets only).
snomote_add_module(capture
  SOURCES image_folder_camera.cpp mjpeg_stream.cpp
  PUBLIC_DEPS snomote::core snomote::opencv)
