# Third-party dependencies, all from Debian 12 packages (cmake/setup-debian.sh installs them).
# Found with find_path/find_library or pkg-config so the same code works natively and against a
# cross sysroot (toolchains/). Third-party headers are SYSTEM includes.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d flann video)

find_path(GEOGRAPHICLIB_INCLUDE_DIR GeographicLib/LocalCartesian.hpp REQUIRED)
find_library(GEOGRAPHICLIB_LIBRARY GeographicLib REQUIRED)
add_library(snomote_dep_geographiclib INTERFACE)
target_include_directories(snomote_dep_geographiclib SYSTEM INTERFACE ${GEOGRAPHICLIB_INCLUDE_DIR})
target_link_libraries(snomote_dep_geographiclib INTERFACE ${GEOGRAPHICLIB_LIBRARY})
add_library(snomote::geographiclib ALIAS snomote_dep_geographiclib)

# toml++ is used header-only (one translation unit includes it: src/core/config.cpp).
find_path(TOMLPP_INCLUDE_DIR toml++/toml.h REQUIRED)
add_library(snomote_dep_tomlpp INTERFACE)
target_include_directories(snomote_dep_tomlpp SYSTEM INTERFACE ${TOMLPP_INCLUDE_DIR})
target_compile_definitions(snomote_dep_tomlpp INTERFACE TOML_HEADER_ONLY=1 TOML_ENABLE_FORMATTERS=1)
add_library(snomote::tomlpp ALIAS snomote_dep_tomlpp)

pkg_check_modules(LIBGPIOD REQUIRED IMPORTED_TARGET libgpiod)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_library(snomote_dep_opencv INTERFACE)
target_include_directories(snomote_dep_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(snomote_dep_opencv INTERFACE ${OpenCV_LIBS})
add_library(snomote::opencv ALIAS snomote_dep_opencv)

# cpp-httplib: Debian builds it as a shared library (libcpp-httplib.so.0.11); its pkg-config
# flags say which optional parts (OpenSSL, zlib, brotli) the library was built with, and the
# header must be compiled with the same, so take them from there.
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# nlohmann/json, header-only: the web server's JSON documents and the tests that parse them.
find_path(NLOHMANN_JSON_INCLUDE_DIR nlohmann/json.hpp REQUIRED)
add_library(snomote_dep_nlohmann_json INTERFACE)
target_include_directories(snomote_dep_nlohmann_json SYSTEM INTERFACE ${NLOHMANN_JSON_INCLUDE_DIR})
add_library(snomote::json ALIAS snomote_dep_nlohmann_json)
