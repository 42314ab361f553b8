snomote_add_module(can SOURCES socket_can.cpp PUBLIC_DEPS snomote::core)
