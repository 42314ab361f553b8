snomote_add_module(adc SOURCES iio_adc.cpp PUBLIC_DEPS snomote::core snomote::weather)
