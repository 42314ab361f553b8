#!/bin/sh
# Installs everything snomote needs from Debian 12's own packages. Idempotent: run it as often
# as you like; it only calls apt-get when a package is missing.
#   cmake/setup-debian.sh          native build, tests, benchmarks, fuzzing (clang + libFuzzer)
#   cmake/setup-debian.sh --cross  also the arm64/armhf cross toolchains, qemu-user and mmdebstrap
set -eu

packages="build-essential cmake ninja-build pkg-config git ca-certificates
  libopencv-dev libeigen3-dev libgeographiclib-dev libgpiod-dev libsystemd-dev
  libtomlplusplus-dev libcpp-httplib-dev nlohmann-json3-dev libgtest-dev libgmock-dev
  libbenchmark-dev systemd procps libxml2-utils valgrind clang libclang-rt-14-dev chromium"
if [ "${1:-}" = "--cross" ]; then
  # mmdebstrap builds the target sysroots (cmake/make-sysroot.sh); gpg and arch-test are
  # what it would pull in as recommends for keyring and foreign-architecture checks.
  packages="$packages crossbuild-essential-arm64 crossbuild-essential-armhf qemu-user mmdebstrap
    gpg arch-test dpkg-dev"
fi

missing=""
for p in $packages; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "setup-debian: missing packages:$missing; run as root" >&2
    exit 1
  fi
  echo "setup-debian: installing$missing" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # shellcheck disable=SC2086
  apt-get install -y -qq --no-install-recommends $missing
fi
