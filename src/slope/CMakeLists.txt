# Visual terrain slope (thesis 3.2): Eigen/OpenCV only, no hardware.
snomote_add_module(slope
  SOURCES dense.cpp sparse.cpp fit.cpp
  PUBLIC_DEPS snomote::opencv
  PRIVATE_DEPS snomote::core)
