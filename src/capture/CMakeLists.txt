# Camera sources behind hal::Camera. The image-folder replay needs no device.
snomote_add_module(capture
  SOURCES image_folder_camera.cpp
  PUBLIC_DEPS snomote::core snomote::opencv)
