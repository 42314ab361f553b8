# libFuzzer targets (clang only): SNOMOTE_BUILD_FUZZ=ON, built and run by tests/fuzz/run-fuzz.sh.
# Each target is instrumented with -fsanitize=fuzzer plus ASan and UBSan; the libraries it links
# are built with the same sanitizers through SNOMOTE_SANITIZE (set by the script) and with
# -fsanitize=fuzzer-no-link for coverage.
foreach(target nmea_parser_fuzz config_fuzz)
  add_executable(${target} ${target}.cpp)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(nmea_parser_fuzz PRIVATE snomote::gps snomote_warnings)
target_link_libraries(config_fuzz PRIVATE snomote::core snomote_warnings)
