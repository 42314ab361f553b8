# DAMN control (thesis 3.3): Eigen/OpenCV only, no hardware.
snomote_add_module(control
  SOURCES camera_geometry.cpp arbiter.cpp goal_pursuit.cpp slope_avoidance.cpp vehicle.cpp
          controller.cpp
  PUBLIC_DEPS Eigen3::Eigen snomote::slope
  PRIVATE_DEPS snomote::core)
