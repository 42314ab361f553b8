snomote_add_module(features
  SOURCES extractor.cpp corner_extractor.cpp level_corners.cpp matching.cpp corner_tracker.cpp
  PUBLIC_DEPS snomote::opencv snomote::slam snomote::core)
# The Harris and smoothing row loops are written tap-outer over whole rows so they vectorise;
# GCC 12's -O2 cost model ("very cheap") skips every loop whose trip count needs an epilogue.
set_source_files_properties(corner_extractor.cpp PROPERTIES COMPILE_OPTIONS "-ftree-vectorize;-fvect-cost-model=dynamic")
