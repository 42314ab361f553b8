snomote_add_module(vision
  SOURCES enhance.cpp
  PUBLIC_DEPS snomote::opencv Eigen3::Eigen
  PRIVATE_DEPS snomote::core)
