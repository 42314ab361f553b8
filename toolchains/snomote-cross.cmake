# Shared part of the cross toolchain files (toolchains/aarch64-linux-gnu.cmake and
# toolchains/arm-linux-gnueabihf.cmake set SNOMOTE_CROSS_TRIPLET, SNOMOTE_CROSS_DEBARCH,
# SNOMOTE_CROSS_QEMU and CMAKE_SYSTEM_PROCESSOR, then include this file).
# Debian's cross compilers (crossbuild-essential-<debarch>) build against a Debian 12 sysroot of
# the target made by cmake/make-sysroot.sh; the unit tests run under qemu-user through
# CMAKE_CROSSCOMPILING_EMULATOR, so `ctest` works unchanged on the build machine.
set(CMAKE_SYSTEM_NAME Linux)

# Sysroot: -DSNOMOTE_SYSROOT=..., else $SNOMOTE_SYSROOT, else build/sysroot-<debarch> in the
# source tree. CMAKE_SOURCE_DIR is not set yet in every toolchain pass (try_compile), hence the
# path relative to this file.
if(NOT SNOMOTE_SYSROOT)
  if(DEFINED ENV{SNOMOTE_SYSROOT} AND NOT "$ENV{SNOMOTE_SYSROOT}" STREQUAL "")
    set(SNOMOTE_SYSROOT "$ENV{SNOMOTE_SYSROOT}")
  else()
    get_filename_component(SNOMOTE_SYSROOT
      "${CMAKE_CURRENT_LIST_DIR}/../build/sysroot-${SNOMOTE_CROSS_DEBARCH}" ABSOLUTE)
  endif()
endif()
set(SNOMOTE_SYSROOT "${SNOMOTE_SYSROOT}" CACHE PATH
    "Debian ${SNOMOTE_CROSS_DEBARCH} sysroot (cmake/make-sysroot.sh ${SNOMOTE_CROSS_DEBARCH} DIR)")
if(NOT EXISTS "${SNOMOTE_SYSROOT}/usr/include/${SNOMOTE_CROSS_TRIPLET}")
  message(FATAL_ERROR "No ${SNOMOTE_CROSS_DEBARCH} sysroot at ${SNOMOTE_SYSROOT}: run "
                      "cmake/make-sysroot.sh ${SNOMOTE_CROSS_DEBARCH} ${SNOMOTE_SYSROOT}")
endif()
# try_compile projects see these too.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES SNOMOTE_SYSROOT)

set(CMAKE_SYSROOT "${SNOMOTE_SYSROOT}")
set(CMAKE_C_COMPILER ${SNOMOTE_CROSS_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${SNOMOTE_CROSS_TRIPLET}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${SNOMOTE_CROSS_TRIPLET})

# Extract-mode sysroots keep /lib and /usr/lib apart (no merged /usr), and the shared libraries'
# own dependencies (OpenCV -> BLAS, GDAL, ...) are only found through -rpath-link.
set(_snomote_rpath_link
    "-Wl,-rpath-link,${SNOMOTE_SYSROOT}/usr/lib/${SNOMOTE_CROSS_TRIPLET}"
    "-Wl,-rpath-link,${SNOMOTE_SYSROOT}/lib/${SNOMOTE_CROSS_TRIPLET}"
    "-Wl,-rpath-link,${SNOMOTE_SYSROOT}/usr/lib/${SNOMOTE_CROSS_TRIPLET}/blas"
    "-Wl,-rpath-link,${SNOMOTE_SYSROOT}/usr/lib/${SNOMOTE_CROSS_TRIPLET}/lapack")
string(JOIN " " _snomote_rpath_link ${_snomote_rpath_link})
set(CMAKE_EXE_LINKER_FLAGS_INIT "${_snomote_rpath_link}")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "${_snomote_rpath_link}")
set(CMAKE_MODULE_LINKER_FLAGS_INIT "${_snomote_rpath_link}")

# Libraries, headers and packages only from the sysroot; programs from the build machine.
set(CMAKE_FIND_ROOT_PATH "${SNOMOTE_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# pkg-config reads only the sysroot's .pc files and prefixes their paths with the sysroot.
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${SNOMOTE_SYSROOT}")
set(ENV{PKG_CONFIG_LIBDIR}
    "${SNOMOTE_SYSROOT}/usr/lib/${SNOMOTE_CROSS_TRIPLET}/pkgconfig:${SNOMOTE_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

# qemu -L points the emulated dynamic loader at the sysroot. (With -L /usr/<triplet> instead,
# any program that creates a thread hangs on these machines.)
find_program(SNOMOTE_QEMU ${SNOMOTE_CROSS_QEMU})
if(SNOMOTE_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${SNOMOTE_QEMU};-L;${SNOMOTE_SYSROOT}")
else()
  message(WARNING "${SNOMOTE_CROSS_QEMU} not found (package qemu-user): tests cannot run")
endif()
