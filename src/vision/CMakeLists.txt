snomote_add_module(vision
  SOURCES enhance.cpp horizon_cues.cpp horizon.cpp edge_front.cpp baselines.cpp config.cpp
  PUBLIC_DEPS snomote::opencv Eigen3::Eigen
  PRIVATE_DEPS snomote::core)
