# Warning flags for every snomote target (STYLE.md 13); -Werror when SNOMOTE_WERROR is on (CI).
add_library(snomote_warnings INTERFACE)
target_compile_options(snomote_warnings INTERFACE
  -Wall -Wextra -Wshadow -Wnon-virtual-dtor -Wpedantic -Wcast-align -Wunused
  -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${SNOMOTE_WERROR}>:-Werror>
  # No fused multiply-adds behind our back: GCC contracts a*b+c on aarch64 but not on x86-64, so
  # without this the rover and the build machine compute different floating-point results.
  $<$<CXX_COMPILER_ID:GNU>:-ffp-contract=off>
  # GCC 12 reports std::string appends as overlapping memcpy at -O2 (GCC bug 105329).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
