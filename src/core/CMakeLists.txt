snomote_add_module(core
  SOURCES clock.cpp log.cpp scheduler.cpp config.cpp realtime.cpp
  PUBLIC_DEPS Threads::Threads
  PRIVATE_DEPS snomote::tomlpp)
