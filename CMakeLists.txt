# snomote: navigation daemon of an autonomous glacier snow rover.
# Layout: include/snomote/<module>/ public headers, src/<module>/ and drivers/<driver>/
# implementations, one library target per module with a snomote::<module> alias.
cmake_minimum_required(VERSION 3.25)
project(snomote VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Navigation daemon of an autonomous glacier snow rover")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE OFF)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(SNOMOTE_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
option(SNOMOTE_BUILD_TESTS "Build the unit tests" ON)
option(SNOMOTE_BUILD_BENCH "Build snomote-bench" ON)
option(SNOMOTE_BUILD_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
set(SNOMOTE_SANITIZE "" CACHE STRING "Sanitizers to build with: empty or 'address;undefined'")
set(SNOMOTE_SHARED_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Real external test data (../shared/data), read by tests and benchmarks")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

include(GNUInstallDirs)
execute_process(COMMAND git describe --always --dirty WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                OUTPUT_VARIABLE SNOMOTE_GIT_DESCRIBE OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT SNOMOTE_GIT_DESCRIBE)
  set(SNOMOTE_GIT_DESCRIBE "unknown")
endif()
if(SNOMOTE_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SNOMOTE_BUILD_FUZZ needs clang (libFuzzer): configure with CXX=clang++ "
                        "or use tests/fuzz/run-fuzz.sh")
  endif()
  # Coverage instrumentation for everything the fuzz targets link.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
include(SnomoteWarnings)
include(SnomoteSanitizers)
include(SnomoteDependencies)
include(SnomoteModule)

if(SNOMOTE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(src)
add_subdirectory(drivers)
add_subdirectory(tests)

# Install rules (config, unit, sysusers, udev) and the .deb: cmake/SnomotePackaging.cmake.
include(SnomotePackaging)
