# Install rules and CPack: a .deb (arm64 from the aarch64 preset, armhf, or the build machine's
# architecture natively) with
#   /usr/bin/snomoted
#   /etc/snomote/snomoted.toml                 a conffile (local edits survive upgrades)
#   /usr/lib/systemd/system/snomoted.service   not enabled on install (it drives motors)
#   /usr/lib/sysusers.d/snomote.conf           the snomote user + groups (postinst runs sysusers)
#   /usr/lib/udev/rules.d/60-snomote.rules     gpiochip and PWM sysfs to group gpio
#   /usr/lib/modules-load.d/snomote.conf       drivers of the allowed device classes
#   /usr/share/doc/snomote/README.md
# The state/log directories (/var/lib/snomote, /var/log/snomote) are made by systemd
# (StateDirectory=, LogsDirectory= in the unit).
#   cmake --build --preset aarch64 && (cd build/aarch64 && cpack)   -> build/aarch64/snomote_*.deb
install(FILES config/snomoted.toml DESTINATION /etc/snomote)
install(FILES systemd/snomoted.service DESTINATION lib/systemd/system)
install(FILES systemd/snomote.sysusers.conf DESTINATION lib/sysusers.d RENAME snomote.conf)
install(FILES systemd/60-snomote.rules DESTINATION lib/udev/rules.d)
install(FILES systemd/snomote.modules-load.conf DESTINATION lib/modules-load.d RENAME snomote.conf)
if(EXISTS ${PROJECT_SOURCE_DIR}/README.md)
  install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
endif()

set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "snomote")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_CONTACT "snomote engineers <snomote@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_DESCRIPTION
    "snomoted drives a small autonomous snow rover across a glacier with one camera and a\n\
consumer GPS, and logs georeferenced weather data on the way. It runs as a hardened\n\
systemd service under its own user.")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION "misc")
set(CPACK_DEBIAN_PACKAGE_PRIORITY "optional")
if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "arm64")
elseif(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR MATCHES "arm")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "armhf")
endif()
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/cmake/deb/conffiles ${PROJECT_SOURCE_DIR}/cmake/deb/postinst
    ${PROJECT_SOURCE_DIR}/cmake/deb/prerm ${PROJECT_SOURCE_DIR}/cmake/deb/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_STRIP_FILES TRUE)

# Depends: dpkg-shlibdeps cannot see a cross sysroot's libraries (no dpkg database there), so
# cmake/deb-depends.sh maps the binary's NEEDED sonames to packages when cpack runs (the binary
# must be built by then). systemd: sysusers and the unit; procps: /bin/kill for ExecReload=.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS OFF)
file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/SnomoteCPackOptions.cmake CONTENT
"execute_process(COMMAND ${PROJECT_SOURCE_DIR}/cmake/deb-depends.sh $<TARGET_FILE:snomoted>
                OUTPUT_VARIABLE _snomote_shlib_depends OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE _snomote_rc)
if(NOT _snomote_rc EQUAL 0)
  message(FATAL_ERROR \"cmake/deb-depends.sh failed for $<TARGET_FILE:snomoted>\")
endif()
set(CPACK_DEBIAN_PACKAGE_DEPENDS \"\${_snomote_shlib_depends}, systemd, procps\")
")
set(CPACK_PROJECT_CONFIG_FILE ${CMAKE_BINARY_DIR}/SnomoteCPackOptions.cmake)
include(CPack)
