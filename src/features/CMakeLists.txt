snomote_add_module(features
  SOURCES extractor.cpp
  PUBLIC_DEPS snomote::opencv snomote::slam)
