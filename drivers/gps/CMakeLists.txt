# GPS: NMEA 0183 parser, termios serial port and the receiver that ties them together.
snomote_add_module(gps
  SOURCES nmea_parser.cpp termios_serial_port.cpp gps_receiver.cpp
  PUBLIC_DEPS snomote::core)
