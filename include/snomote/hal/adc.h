#pragma once
// One analog input channel (weather sensors and battery voltage through an ADC).

namespace snomote::hal {

class AdcChannel {
public:
    virtual ~AdcChannel() = default;
    // Reads the channel and converts it to volts at the ADC pin (raw + offset) * scale.
    // Returns false on a read error and leaves `volts` unchanged.
    virtual bool readVolts(double& volts) = 0;
    // True when the last successful read returned the lowest or highest code of the converter
    // (the input is at or beyond a rail, so the value is not trustworthy).
    virtual bool lastAtRail() const { return false; }
};

}  // namespace snomote::hal
