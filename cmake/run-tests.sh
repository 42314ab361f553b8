#!/bin/sh
# The whole test suite, as CI runs it (.ci/run): every step must pass.
#   1. native build with warnings as errors, all unit tests
#   2. AddressSanitizer + UndefinedBehaviorSanitizer build, all unit tests
#   3. short fuzzing smoke run of the NMEA and config parsers (when clang is installed)
#   4. systemd unit checks (systemd-analyze verify and security rating)
#   5. aarch64 cross build, its checks under qemu, and the .deb
# Run cmake/setup-debian.sh --cross first (the README's test line does).
# SNOMOTE_SKIP="asan cross" skips steps by name for a quicker local run (CI skips nothing).
set -eu
cd "$(dirname "$0")/.."
export SNOMOTE_WERROR=ON
skip="${SNOMOTE_SKIP:-}"
jobs="$(nproc)"
summary=""

step() {
  name="$1"; shift
  case " $skip " in *" $name "*) summary="$summary\n  $name: skipped"; return 0 ;; esac
  echo "=== $name: $*" >&2
  start=$(date +%s)
  "$@"
  summary="$summary\n  $name: ok ($(( $(date +%s) - start )) s)"
}

native() {
  cmake --preset default >/dev/null
  cmake --build --preset default -j "$jobs"
  ctest --preset default -j "$jobs"
}
asan() {
  cmake --preset asan >/dev/null
  cmake --build --preset asan -j "$jobs"
  ctest --preset asan -j "$jobs"
}

step native native
step asan asan
if [ -x tests/fuzz/run-fuzz.sh ]; then step fuzz tests/fuzz/run-fuzz.sh 20; fi
if [ -x cmake/check-systemd.sh ]; then step systemd cmake/check-systemd.sh; fi
if [ -x cmake/check-cross.sh ]; then step cross cmake/check-cross.sh; fi
printf "run-tests: all steps passed:$summary\n" >&2
