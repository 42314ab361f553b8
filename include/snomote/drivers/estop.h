#pragma once
// The e-stop input and the status LED, both on hal::GpioLine.

#include <atomic>
#include <cstdint>

#include "snomote/hal/gpio.h"

namespace snomote::drivers {

// E-stop button or relay contact. The line is requested active-low with a pull-up (the
// contact pulls it to ground when pressed), so get() reads true while pressed. An open wire
// reads released: the input cannot see it, which is why the power relay also watches the CAN
// heartbeat (drivers/can/README.md). Debouncing is asymmetric, in the safe direction: the first
// pressed sample counts at once (the caller sets neutral and disarms immediately); release needs
// debounce_ns of continuous released samples. A read error counts as pressed.
class EStop {
  public:
    enum class Event { None, Pressed, Released };

    EStop(hal::GpioLine& line, int64_t debounce_ns) : line_(line), debounce_ns_(debounce_ns) {}

    // Samples the line (call it often: the watchdog thread does every poll). Returns the
    // change, if any. Never logs.
    Event poll(int64_t now_ns);
    bool pressed() const { return pressed_.load(std::memory_order_acquire); }
    uint64_t presses() const { return presses_.load(std::memory_order_relaxed); }
    uint64_t readErrors() const { return read_errors_.load(std::memory_order_relaxed); }

  private:
    hal::GpioLine& line_;
    int64_t debounce_ns_;
    int64_t released_since_ns_ = -1;
    std::atomic<bool> pressed_{false};
    std::atomic<uint64_t> presses_{0};
    std::atomic<uint64_t> read_errors_{0};
};

// Status LED: one blink pattern per state, 20 slots of 100 ms (a 2 s cycle).
class StatusLed {
  public:
    enum class State { Disarmed, Armed, Failsafe, EStop, Fault };

    explicit StatusLed(hal::GpioLine& line) : line_(line) {}

    // Pattern bit for `state` at `now_ns` (bit i of the mask = slot i lit).
    //   Disarmed  slow blink, 1 s on / 1 s off
    //   Armed     steady on
    //   Failsafe  fast blink, 5 Hz (a hold, slow or stop reaction is active)
    //   EStop     double flash every 2 s
    //   Fault     one short flash every 2 s (a device failed)
    static uint32_t pattern(State state);
    static bool level(State state, int64_t now_ns);
    // Hot path: writes the line when its level changes. False when the write failed.
    bool update(State state, int64_t now_ns);

  private:
    hal::GpioLine& line_;
    bool known_ = false;
    bool lit_ = false;
};

}  // namespace snomote::drivers
