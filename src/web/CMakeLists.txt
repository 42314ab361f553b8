# The operator's view (src/web/README.md). The page is compiled in: page.html becomes a string
# constant at configure time (a change to it re-runs the configure step).
set(_page ${CMAKE_CURRENT_SOURCE_DIR}/page.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_page})
file(READ ${_page} SNOMOTE_PAGE_HTML)
if(SNOMOTE_PAGE_HTML MATCHES "\\)snomote_page\"")
  message(FATAL_ERROR "src/web/page.html must not contain the raw-string delimiter )snomote_page\"")
endif()
configure_file(page_html.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/page_html.cpp @ONLY)

snomote_add_module(web
  SOURCES server.cpp status_json.cpp annotate.cpp snapshot.cpp command.cpp security.cpp
          ${CMAKE_CURRENT_BINARY_DIR}/page_html.cpp
  PUBLIC_DEPS snomote::opencv
  PRIVATE_DEPS snomote::core PkgConfig::CPPHTTPLIB snomote::json Threads::Threads)
