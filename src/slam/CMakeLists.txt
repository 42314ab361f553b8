snomote_add_module(slam
  SOURCES camera_model.cpp inverse_depth.cpp landmark_pool.cpp resample.cpp fast_slam.cpp visual_odometry.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS snomote::geographiclib snomote::core)
