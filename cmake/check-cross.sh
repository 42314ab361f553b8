#!/bin/sh
# Cross build check (CI): makes the Debian sysroot, cross-builds snomoted and the unit tests
# labelled core, runs them under qemu-user, and builds and inspects the .deb.
#   cmake/check-cross.sh [arm64|armhf]      (default arm64; run cmake/setup-debian.sh --cross first)
# Steps (each timed; the first failure stops with a non-zero exit):
#   1. cmake/make-sysroot.sh ARCH build/sysroot-ARCH (skipped when complete; $SNOMOTE_SYSROOT
#      overrides the directory)
#   2. configure the aarch64/armhf preset (-Werror unless SNOMOTE_WERROR=OFF), build only
#      snomoted and snomote-core-tests
#   3. under qemu: snomoted --version, --check-config on config/snomoted.toml and config/sim.toml
#      (and a broken file, which must exit 2), then the ctest preset (label core)
#   4. cpack -G DEB, then dpkg-deb -I/-c and checks of its architecture, files and conffiles
set -eu
cd "$(dirname "$0")/.."
src=$(pwd)
arch=${1:-arm64}
case "$arch" in
  arm64) preset=aarch64; triplet=aarch64-linux-gnu; qemu=qemu-aarch64 ;;
  armhf) preset=armhf; triplet=arm-linux-gnueabihf; qemu=qemu-arm ;;
  *) echo "usage: $0 [arm64|armhf]" >&2; exit 64 ;;
esac
sysroot=${SNOMOTE_SYSROOT:-$src/build/sysroot-$arch}
export SNOMOTE_SYSROOT="$sysroot"
build=$src/build/$preset
jobs=${SNOMOTE_JOBS:-2}
werror=${SNOMOTE_WERROR:-ON}

start_all=$(date +%s)
step_start=$start_all
step() {
  now=$(date +%s)
  echo "check-cross: == $* (at +$((now - start_all)) s)"
  step_start=$now
}
done_step() {
  echo "check-cross:    done in $(($(date +%s) - step_start)) s"
}
fail() {
  echo "check-cross: FAILED: $*" >&2
  exit 1
}
machine_of() {
  LC_ALL=C readelf -h "$1" | sed -n 's/^ *Machine: *//p'
}

for tool in "$triplet-g++" "$qemu" mmdebstrap cmake ninja cpack dpkg-deb readelf; do
  command -v "$tool" >/dev/null || fail "$tool missing: run cmake/setup-debian.sh --cross (as root)"
done

step "1. sysroot $sysroot"
cmake/make-sysroot.sh "$arch" "$sysroot" || fail "make-sysroot"
done_step

step "2. configure and build preset $preset (SNOMOTE_WERROR=$werror, -j$jobs)"
mkdir -p "$build"
cmake --preset "$preset" -G Ninja -DSNOMOTE_WERROR="$werror" >"$build/configure.log" 2>&1 ||
  { cat "$build/configure.log"; fail "configure $preset"; }
cmake --build --preset "$preset" -j"$jobs" --target snomoted snomote-core-tests ||
  fail "build $preset"
machine=$(machine_of "$build/bin/snomoted")
echo "check-cross:    bin/snomoted is an ELF for $machine"
done_step

step "3. run under $qemu -L $sysroot"
# run EXPECTED_EXIT ARGS...: snomoted ARGS under qemu must exit with EXPECTED_EXIT.
run() {
  expected=$1
  shift
  echo "check-cross:    \$ snomoted $*"
  set +e
  out=$("$qemu" -L "$sysroot" "$build/bin/snomoted" "$@" 2>&1)
  rc=$?
  set -e
  printf '%s\n' "$out" | sed 's/^/      /'
  [ "$rc" -eq "$expected" ] || fail "snomoted $* under $qemu exited $rc, expected $expected"
}
run 0 --version
case "$out" in snomoted*) ;; *) fail "snomoted --version printed '$out'" ;; esac
for cfg in config/snomoted.toml config/sim.toml; do
  run 0 --check-config "$cfg"
done
# A broken file must be refused with exit code 2 (so the checks above are not vacuous).
bad=$build/check-cross-bad.toml
printf '[loop]\nrate_hz = "fast"\n' >"$bad"
run 2 --check-config "$bad"
ctest --preset "$preset" -j"$jobs" || fail "ctest --preset $preset under $qemu"
done_step

step "4. package (cpack -G DEB)"
rm -f "$build"/snomote_*.deb
(cd "$build" && cpack -G DEB >"$build/cpack.log" 2>&1) || { cat "$build/cpack.log"; fail "cpack"; }
deb=$(ls "$build"/snomote_*_"$arch".deb 2>/dev/null | head -n 1)
[ -n "$deb" ] || fail "cpack made no snomote_*_$arch.deb"
echo "check-cross:    $deb"
for script in postinst prerm postrm; do
  sh -n "cmake/deb/$script" || fail "cmake/deb/$script has a shell syntax error"
done
info=$(dpkg-deb -I "$deb") || fail "dpkg-deb -I"
contents=$(dpkg-deb -c "$deb") || fail "dpkg-deb -c"
echo "check-cross:    \$ dpkg-deb -I $(basename "$deb")"
printf '%s\n' "$info" | sed 's/^/      /'
echo "check-cross:    \$ dpkg-deb -c $(basename "$deb")"
printf '%s\n' "$contents" | sed 's/^/      /'
[ "$(dpkg-deb -f "$deb" Architecture)" = "$arch" ] || fail "package architecture is not $arch"
for path in ./usr/bin/snomoted ./etc/snomote/snomoted.toml ./usr/lib/systemd/system/snomoted.service \
            ./usr/lib/sysusers.d/snomote.conf ./usr/lib/udev/rules.d/60-snomote.rules \
            ./usr/lib/modules-load.d/snomote.conf; do
  printf '%s\n' "$contents" | grep -q " $path\$" || fail "package lacks $path"
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
dpkg-deb -e "$deb" "$tmp/control"
grep -qx /etc/snomote/snomoted.toml "$tmp/control/conffiles" || fail "snomoted.toml is not a conffile"
dpkg-deb -x "$deb" "$tmp/root"
[ "$(machine_of "$tmp/root/usr/bin/snomoted")" = "$machine" ] ||
  fail "the packaged snomoted is not built for $machine"
done_step

echo "check-cross: all $arch checks passed in $(($(date +%s) - start_all)) s"
