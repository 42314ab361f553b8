#pragma once
// One analog input channel (weather sensors and battery voltage through an ADC).

namespace snomote::hal {

class AdcChannel {
public:
    virtual ~AdcChannel() = default;
    // Reads the channel and converts it to volts at the ADC pin (raw + offset) * scale.
    // Returns false on a read error and leaves `volts` unchanged.
    virtual bool readVolts(double& volts) = 0;
};

}  // namespace snomote::hal
