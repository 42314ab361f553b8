configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/snomote/version.h @ONLY)

# Everything of the daemon but main(), so tests can drive it.
snomote_add_module(daemon
  SOURCES options.cpp signals.cpp notify.cpp daemon.cpp safe_stop.cpp actuate.cpp sim_hardware.cpp
          pipeline.cpp sources.cpp replay.cpp camera_source.cpp vision_stage.cpp web_link.cpp
          web_vision.cpp
  PUBLIC_DEPS snomote::core snomote::failsafe snomote::can Eigen3::Eigen snomote::opencv
  PRIVATE_DEPS PkgConfig::LIBSYSTEMD snomote::gpio snomote::sim snomote::gps snomote::adc
               snomote::slam snomote::mission snomote::control snomote::record
               snomote::capture snomote::v4l2 snomote::vision snomote::slope snomote::features
               snomote::geographiclib snomote::web)
target_include_directories(snomote_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                                 ${CMAKE_CURRENT_BINARY_DIR}/generated)

add_executable(snomoted main.cpp)
target_link_libraries(snomoted PRIVATE snomote::daemon snomote_warnings)
install(TARGETS snomoted DESTINATION ${CMAKE_INSTALL_BINDIR})
