# Cross build for 64-bit ARM boards (Debian arm64): compilers from crossbuild-essential-arm64,
# libraries from a sysroot made by `cmake/make-sysroot.sh arm64 build/sysroot-arm64`.
#   cmake --preset aarch64 [-DSNOMOTE_SYSROOT=DIR]
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(SNOMOTE_CROSS_TRIPLET aarch64-linux-gnu)
set(SNOMOTE_CROSS_DEBARCH arm64)
set(SNOMOTE_CROSS_QEMU qemu-aarch64)
include(${CMAKE_CURRENT_LIST_DIR}/snomote-cross.cmake)
