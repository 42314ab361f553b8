#pragma once
// A single GPIO line (H-bridge direction/enable, e-stop input, status LED).
// Implemented by drivers/gpio (libgpiod 1.6) and by fakes in tests and the simulator.

namespace snomote::hal {

class GpioLine {
public:
    virtual ~GpioLine() = default;
    // Output lines: drives the line; returns false on error. Hot path, never logs.
    virtual bool set(bool active) = 0;
    // Input lines: reads the line (active = logical level after active-low handling).
    // Returns false on error and leaves `active` unchanged.
    virtual bool get(bool& active) = 0;
};

}  // namespace snomote::hal
