# SNOMOTE_SANITIZE="address;undefined" builds everything with ASan + UBSan (the asan preset).
if(SNOMOTE_SANITIZE)
  foreach(s IN LISTS SNOMOTE_SANITIZE)
    if(NOT s MATCHES "^(address|undefined|thread|leak)$")
      message(FATAL_ERROR "SNOMOTE_SANITIZE: unknown sanitizer '${s}'")
    endif()
  endforeach()
  list(JOIN SNOMOTE_SANITIZE "," _san)
  add_compile_options(-fsanitize=${_san} -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${_san})
  add_compile_definitions(SNOMOTE_SANITIZED=1)
  # At -O0 (plain Debug) the simulator-driven tests ran 40x slower than native (one took 5 min
  # of CI); -O1 is the optimisation the sanitizers' documentation recommends, keeps assertions
  # (no NDEBUG) and still gives usable stack traces.
  # GCC 12's flow warnings at -O1 under instrumentation are false positives here (inside
  # libstdc++'s std::regex, new/free through the allocation counter, snprintf ranges); the
  # native build keeps them all as errors, this build is for the runtime checks.
  # -g1 (line tables only) after Debug's -g: the sanitizers' stack traces keep file:line, and
  # the build compiles about a quarter faster (it is the longest step of CI).
  add_compile_options($<$<CONFIG:Debug>:-O1> $<$<CONFIG:Debug>:-g1> -Wno-maybe-uninitialized -Wno-mismatched-new-delete
                      -Wno-format-truncation)
endif()
