# Science log, track writers and the raw dataset recorder. Only raw_recorder.cpp uses OpenCV
# (to encode frames); the science log and the track writers need nothing but POSIX.
snomote_add_module(record
  SOURCES file_system.cpp utc.cpp science_log.cpp track_writer.cpp raw_recorder.cpp recorder.cpp
  PUBLIC_DEPS snomote::core Threads::Threads
  PRIVATE_DEPS snomote::opencv)
