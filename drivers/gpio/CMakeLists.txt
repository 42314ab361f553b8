snomote_add_module(gpio SOURCES gpiod_line.cpp PUBLIC_DEPS snomote::core PRIVATE_DEPS PkgConfig::LIBGPIOD)
