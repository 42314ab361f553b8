snomote_add_module(vision
  SOURCES enhance.cpp horizon_cues.cpp horizon.cpp edge_front.cpp baselines.cpp config.cpp terrain_horizon.cpp skyline_compass.cpp
  PUBLIC_DEPS snomote::opencv Eigen3::Eigen
  PRIVATE_DEPS snomote::core)
# The front end's per-pixel loops are written to be vectorised; GCC's -O2 only vectorises with
# its "very cheap" cost model, which leaves them scalar (2.5 times the instructions).
set_source_files_properties(edge_front.cpp PROPERTIES COMPILE_OPTIONS "-ftree-vectorize;-fvect-cost-model=dynamic")
