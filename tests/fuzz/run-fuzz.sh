#!/bin/sh
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for SECONDS (default 20):
#   tests/fuzz/run-fuzz.sh 20      # CI smoke run
#   tests/fuzz/run-fuzz.sh 3600    # a real session
# nmea_parser_fuzz starts from the shared receiver logs, config_fuzz from config/*.toml. New
# corpus entries go to build/fuzz/corpus/ (never into the shared data); crash reproducers to
# build/fuzz/artifacts/. Exits non-zero when a target crashes or fails to build.
set -eu

seconds="${1:-20}"
case "$seconds" in
  ''|*[!0-9]*) echo "usage: $0 [SECONDS]" >&2; exit 2 ;;
esac
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="$root/build/fuzz"
shared="${SNOMOTE_SHARED_DATA_DIR:-$root/../shared/data}"
jobs="${SNOMOTE_FUZZ_BUILD_JOBS:-2}"

command -v clang++ >/dev/null || { echo "run-fuzz: clang++ not found (cmake/setup-debian.sh)" >&2; exit 1; }

CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSNOMOTE_BUILD_FUZZ=ON -DSNOMOTE_BUILD_TESTS=OFF -DSNOMOTE_BUILD_BENCH=OFF \
  -DSNOMOTE_SANITIZE="address;undefined" -DSNOMOTE_WERROR=OFF \
  -DSNOMOTE_SHARED_DATA_DIR="$shared" >/dev/null
cmake --build "$build" -j"$jobs" --target nmea_parser_fuzz config_fuzz

mkdir -p "$build/corpus/nmea" "$build/corpus/config" "$build/artifacts"
status=0

run() {
  name="$1"; shift
  echo "run-fuzz: $name for ${seconds} s" >&2
  if ! "$build/bin/$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 \
      -print_final_stats=1 -artifact_prefix="$build/artifacts/$name-" "$@" \
      2>"$build/$name.log"; then
    echo "run-fuzz: $name FAILED, see $build/$name.log and $build/artifacts/" >&2
    tail -40 "$build/$name.log" >&2
    status=1
  else
    grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb)" "$build/$name.log" >&2 || true
    grep -E "^#[0-9]+.*(DONE|cov:)" "$build/$name.log" | tail -1 >&2 || true
  fi
}

seeds=""
[ -d "$shared/nmea/gpsd" ] && seeds="$shared/nmea/gpsd"
[ -d "$shared/nmea/pynmeagps" ] && seeds="$seeds $shared/nmea/pynmeagps"
# shellcheck disable=SC2086
run nmea_parser_fuzz -max_len=4096 "$build/corpus/nmea" $seeds
cp "$root"/config/*.toml "$build/corpus/config/" 2>/dev/null || true
run config_fuzz -max_len=8192 "$build/corpus/config"
exit $status
