# Warning flags for every snomote target (STYLE.md 13); -Werror when SNOMOTE_WERROR is on (CI).
add_library(snomote_warnings INTERFACE)
target_compile_options(snomote_warnings INTERFACE
  -Wall -Wextra -Wshadow -Wnon-virtual-dtor -Wpedantic -Wcast-align -Wunused
  -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${SNOMOTE_WERROR}>:-Werror>
  # GCC 12 reports std::string appends as overlapping memcpy at -O2 (GCC bug 105329).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
