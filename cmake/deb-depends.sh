#!/bin/sh
# Prints the Debian Depends of the given ELF binaries, e.g. "libc6 (>= 2.36), libstdc++6 (>= 12)".
#   cmake/deb-depends.sh build/aarch64/bin/snomoted
# Why not dpkg-shlibdeps: a cross binary's libraries live in a sysroot without a dpkg database.
# Debian's shared-library packages are Multi-Arch: same, so the package that ships a soname is
# the same on the build machine; its version there comes from the same apt sources as the
# sysroot. Each NEEDED soname is looked up in the build machine's dpkg database; the minimum
# version is that package's upstream version. A soname with no native package is an error.
set -eu
multiarch=$(dpkg-architecture -qDEB_BUILD_MULTIARCH 2>/dev/null || gcc -print-multiarch)
needed=$(for bin in "$@"; do
  LC_ALL=C readelf -d "$bin" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p'
done | sort -u)
deps=""
for soname in $needed; do
  owner=$(dpkg-query -S "/lib/$multiarch/$soname" "/usr/lib/$multiarch/$soname" 2>/dev/null |
          sed -n '1s/^\([^:]*\).*/\1/p')
  if [ -z "$owner" ]; then
    echo "deb-depends: no installed $multiarch package ships $soname (install its -dev package)" >&2
    exit 1
  fi
  version=$(dpkg-query -W -f='${Version}' "$owner:$(dpkg-architecture -qDEB_BUILD_ARCH 2>/dev/null || dpkg --print-architecture)" 2>/dev/null ||
            dpkg-query -W -f='${Version}' "$owner")
  upstream=$(echo "$version" | sed 's/-[^-]*$//; s/+dfsg.*//; s/+ds.*//')
  deps="$deps$owner (>= $upstream)
"
done
printf '%s' "$deps" | sort -u | paste -sd, - | sed 's/,/, /g'
