snomote_add_module(features
  SOURCES extractor.cpp matching.cpp
  PUBLIC_DEPS snomote::opencv snomote::slam)
