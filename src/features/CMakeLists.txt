snomote_add_module(features
  SOURCES extractor.cpp corner_extractor.cpp matching.cpp
  PUBLIC_DEPS snomote::opencv snomote::slam snomote::core)
