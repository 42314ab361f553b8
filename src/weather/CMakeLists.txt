# Transfer functions of the weather sensors: pure, shared by drivers/adc and the simulator.
snomote_add_module(weather SOURCES transfer.cpp PUBLIC_DEPS snomote::core)
