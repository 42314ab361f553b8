snomote_add_module(mission
  SOURCES mission.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS snomote::core)
