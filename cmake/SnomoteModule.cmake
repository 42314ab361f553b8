# snomote_add_module(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
#   One static library per module, snomote_<NAME>, aliased snomote::<NAME>; public headers
#   from include/, private headers next to the sources.
function(snomote_add_module name)
  cmake_parse_arguments(M "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(snomote_${name} STATIC ${M_SOURCES})
  add_library(snomote::${name} ALIAS snomote_${name})
  target_include_directories(snomote_${name}
    PUBLIC ${PROJECT_SOURCE_DIR}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(snomote_${name} PUBLIC ${M_PUBLIC_DEPS} PRIVATE snomote_warnings ${M_PRIVATE_DEPS})
endfunction()

# snomote_add_test(NAME SOURCES ... DEPS ... [LABELS ...])
#   One GoogleTest binary; tests are discovered when ctest runs (so cross builds discover them
#   under the emulator, not at build time). The label 'core' marks tests that CI runs under qemu.
# snomote-core-tests builds just the tests labelled core (what the cross check runs under qemu).
if(NOT TARGET snomote-core-tests)
  add_custom_target(snomote-core-tests)
endif()

function(snomote_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main snomote_warnings)
  target_compile_definitions(${name} PRIVATE
    SNOMOTE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SNOMOTE_SHARED_DATA_DIR="${SNOMOTE_SHARED_DATA_DIR}"
    SNOMOTE_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
    PROPERTIES LABELS "${T_LABELS}")
  if("core" IN_LIST T_LABELS)
    add_dependencies(snomote-core-tests ${name})
  endif()
endfunction()
