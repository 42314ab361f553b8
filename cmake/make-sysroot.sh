#!/bin/sh
# Builds a Debian 12 sysroot of the target architecture for the cross toolchains (toolchains/).
#   cmake/make-sysroot.sh arm64 build/sysroot-arm64
#   cmake/make-sysroot.sh armhf build/sysroot-armhf
# Why a sysroot and not `apt-get install libopencv-dev:arm64`: libopencv-dev and
# libgeographiclib-dev are not co-installable across architectures, and apt would silently
# remove the native ones. mmdebstrap uses the machine's own apt sources (no mirror argument).
# Idempotent: a complete sysroot carries a stamp file naming its package list, and is skipped.
set -eu

if [ $# -ne 2 ]; then
  echo "usage: $0 arm64|armhf DIR" >&2
  exit 64
fi
arch=$1
dir=$2
case "$arch" in
  arm64) triplet=aarch64-linux-gnu ;;
  armhf) triplet=arm-linux-gnueabihf ;;
  *) echo "make-sysroot: unknown architecture '$arch' (arm64 or armhf)" >&2; exit 64 ;;
esac

packages="libc6-dev,libstdc++-12-dev,libopencv-dev,libgeographiclib-dev,libgpiod-dev,libsystemd-dev,libtomlplusplus-dev,libcpp-httplib-dev,nlohmann-json3-dev,libeigen3-dev,libgtest-dev,libgmock-dev"
stamp="$dir/.snomote-sysroot"
want="$arch $packages"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "make-sysroot: $dir is complete ($arch), nothing to do"
  exit 0
fi

# A half-made or outdated sysroot is thrown away: mmdebstrap wants an empty directory.
rm -rf --one-file-system "$dir"
mkdir -p "$(dirname "$dir")"
echo "make-sysroot: extracting a bookworm $arch sysroot into $dir"
# chrootless: extraction needs no chroot, so nothing is mounted into the sysroot (works in
# containers without mount privileges, and an interrupted run leaves no mounts behind).
mmdebstrap --quiet --mode=chrootless --variant=extract --arch="$arch" --include="$packages" \
  bookworm "$dir"

# Extract mode runs no maintainer scripts, so update-alternatives never ran: make the links it
# would have made. OpenCV needs BLAS/LAPACK at link and run time.
lib="$dir/usr/lib/$triplet"
for alt in blas/libblas.so.3 lapack/liblapack.so.3 blas/libblas.so lapack/liblapack.so; do
  name=$(basename "$alt")
  if [ -e "$lib/$alt" ] && [ ! -e "$lib/$name" ]; then
    ln -sf "$alt" "$lib/$name"
  fi
done
# Debian's absolute library symlinks (libz.so -> /lib/...) would point into the build machine's
# own root; make them relative so the linker and qemu -L follow them inside the sysroot.
find "$dir" -type l -lname '/*' | while read -r link; do
  target=$(readlink "$link")
  if [ -e "$dir$target" ] || [ -L "$dir$target" ]; then
    ln -sfnr "$dir$target" "$link"
  fi
done
for needed in libblas.so.3 liblapack.so.3; do
  if [ ! -e "$lib/$needed" ]; then
    echo "make-sysroot: $lib/$needed is missing after extraction" >&2
    exit 1
  fi
done

echo "$want" >"$stamp"
echo "make-sysroot: done ($(du -sh "$dir" | cut -f1))"
