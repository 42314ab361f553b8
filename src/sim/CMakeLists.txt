# The simulated glacier world (snomote::sim): terrain, renderer, rover, sensors and the hal
# implementations the daemon wires in when [sim] is enabled. Eigen, OpenCV and GeographicLib
# only (STYLE.md 2).
snomote_add_module(sim
  SOURCES terrain.cpp camera_model.cpp renderer.cpp rover.cpp actuators.cpp gps.cpp sensors.cpp
          world.cpp features.cpp scenario.cpp
  PUBLIC_DEPS snomote::core snomote::weather Eigen3::Eigen snomote::opencv
  PRIVATE_DEPS snomote::geographiclib)

# snomote-sim render: writes a dataset (src/sim/README.md) from a scenario; snomote-sim serve:
# the world in real time behind OS interfaces for hardware-in-the-loop runs.
add_executable(snomote-sim tools/snomote_sim.cpp tools/serve.cpp)
target_link_libraries(snomote-sim PRIVATE snomote::sim snomote_warnings)
target_compile_definitions(snomote-sim PRIVATE SNOMOTE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Not installed: the .deb is for the rover, which has no use for the dataset renderer.
