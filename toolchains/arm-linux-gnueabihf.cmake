# Cross build for 32-bit ARM boards (Debian armhf): compilers from crossbuild-essential-armhf,
# libraries from a sysroot made by `cmake/make-sysroot.sh armhf build/sysroot-armhf`.
#   cmake --preset armhf [-DSNOMOTE_SYSROOT=DIR]
set(CMAKE_SYSTEM_PROCESSOR arm)
set(SNOMOTE_CROSS_TRIPLET arm-linux-gnueabihf)
set(SNOMOTE_CROSS_DEBARCH armhf)
set(SNOMOTE_CROSS_QEMU qemu-arm)
include(${CMAKE_CURRENT_LIST_DIR}/snomote-cross.cmake)
