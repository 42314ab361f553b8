#!/bin/sh
# Checks systemd/snomoted.service the way systemd on the rover will see it:
#   1. `systemd-analyze verify` against a staged install (cmake --install BUILD_DIR into
#      BUILD_DIR/systemd-root, plus the build machine's own units and /bin/kill), so the check
#      of ExecStart=/usr/bin/snomoted really finds the built binary. Any message fails.
#   2. `systemd-analyze security --offline=yes`: the exposure rating must be <= 2.5.
#   3. `systemd-sysusers --dry-run` parses the staged sysusers.d file against the build
#      machine's users and groups (what the .deb's postinst will create).
#   cmake/check-systemd.sh [BUILD_DIR]     (default build/default; build it first)
# Exit 0 when both pass; prints both results.
set -eu
cd "$(dirname "$0")/.."
build=${1:-build/default}
max_rating=2.5
unit=snomoted.service

command -v systemd-analyze >/dev/null || { echo "check-systemd: systemd-analyze missing (apt-get install systemd)" >&2; exit 1; }
if [ ! -x "$build/bin/snomoted" ]; then
  echo "check-systemd: $build/bin/snomoted not built (cmake --build $build first)" >&2
  exit 1
fi

# The staged root: our install, merged /usr like Debian 12, and the host's systemd units
# (sysinit.target, multi-user.target, ...) that the unit's default dependencies name.
root=$(cd "$build" && pwd)/systemd-root
rm -rf "$root"
DESTDIR="$root" cmake --install "$build" --prefix /usr >/dev/null
ln -s usr/bin "$root/bin"
ln -s usr/sbin "$root/sbin"
ln -s usr/lib "$root/lib"
for f in /usr/lib/systemd/system/*; do
  [ -e "$root/usr/lib/systemd/system/${f##*/}" ] || cp -a "$f" "$root/usr/lib/systemd/system/"
done
# ExecReload=/bin/kill is Debian's (package procps), not ours.
kill_bin=$(readlink -f /bin/kill 2>/dev/null || true)
if [ -z "$kill_bin" ] || [ ! -x "$kill_bin" ]; then
  echo "check-systemd: /bin/kill missing (apt-get install procps)" >&2
  exit 1
fi
cp "$kill_bin" "$root/usr/bin/kill"
if [ ! -f "$root/usr/lib/systemd/system/$unit" ] || [ ! -x "$root/usr/bin/snomoted" ]; then
  echo "check-systemd: the install of $build lacks the unit or /usr/bin/snomoted" >&2
  exit 1
fi

status=0
verify_out=$(systemd-analyze verify --root="$root" "$unit" 2>&1) && verify_rc=0 || verify_rc=$?
if [ "$verify_rc" -eq 0 ] && [ -z "$verify_out" ]; then
  echo "check-systemd: systemd-analyze verify $unit: ok (against $build installed in $root)"
else
  echo "check-systemd: systemd-analyze verify $unit: FAILED (exit $verify_rc)"
  printf '%s\n' "$verify_out" | sed 's/^/  /'
  status=1
fi

security_out=$(systemd-analyze security --offline=yes --root="$root" "$unit" 2>&1) || true
rating=$(printf '%s\n' "$security_out" | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
if [ -z "$rating" ]; then
  echo "check-systemd: systemd-analyze security gave no rating:"
  printf '%s\n' "$security_out" | sed 's/^/  /'
  exit 1
fi
echo "check-systemd: what systemd-analyze security still counts against $unit:"
printf '%s\n' "$security_out" | grep '✗' | sed 's/  */ /g; s/^/  /'
verdict=$(printf '%s\n' "$security_out" | sed -n 's/.*Overall exposure level for [^:]*: //p')
if awk -v r="$rating" -v m="$max_rating" 'BEGIN { exit !(r <= m) }'; then
  echo "check-systemd: systemd-analyze security --offline=yes $unit: $verdict (<= $max_rating: ok)"
else
  echo "check-systemd: systemd-analyze security --offline=yes $unit: $verdict (> $max_rating: FAILED)"
  status=1
fi

# The build machine's users and groups stand in for the rover's (Debian has dialout, video).
for f in passwd group; do
  [ -f "/etc/$f" ] && cp "/etc/$f" "$root/etc/$f"
done
if sysusers_out=$(systemd-sysusers --dry-run --root="$root" snomote.conf 2>&1); then
  echo "check-systemd: systemd-sysusers --dry-run snomote.conf: ok"
else
  echo "check-systemd: systemd-sysusers --dry-run snomote.conf: FAILED"
  status=1
fi
printf '%s\n' "$sysusers_out" | grep -v '^Would write' | sed 's/^/  /'
exit $status
