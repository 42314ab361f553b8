# The simulated glacier world (snomote::sim): terrain, renderer, rover, sensors and the hal
# implementations the daemon wires in when [sim] is enabled. Eigen, OpenCV and GeographicLib
# only (STYLE.md 2).
snomote_add_module(sim
  SOURCES terrain.cpp camera_model.cpp renderer.cpp rover.cpp actuators.cpp gps.cpp sensors.cpp
          world.cpp features.cpp
  PUBLIC_DEPS snomote::core Eigen3::Eigen snomote::opencv
  PRIVATE_DEPS snomote::geographiclib)
