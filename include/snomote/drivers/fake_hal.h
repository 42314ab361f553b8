#pragma once
// In-memory implementations of the hal interfaces for tests (and anything else that needs a
// stand-in): they record what was written and can be told to fail.

#include <cstdint>
#include <vector>

#include "snomote/hal/adc.h"
#include "snomote/hal/gpio.h"
#include "snomote/hal/pwm.h"

namespace snomote::drivers {

class FakeGpioLine final : public hal::GpioLine {
  public:
    bool set(bool a) override {
        ++writes;
        if (fail) return false;
        active = a;
        return true;
    }
    bool get(bool& a) override {
        ++reads;
        if (fail) return false;
        a = active;
        return true;
    }
    bool active = false;
    bool fail = false;
    uint64_t writes = 0, reads = 0;
};

class FakePwm final : public hal::PwmChannel {
  public:
    bool setPeriodNs(uint32_t p) override {
        if (fail) return fault();
        if (duty_ns > p) duty_ns = 0;
        period_ns = p;
        return true;
    }
    bool setDutyNs(uint32_t d) override {
        if (fail || d > period_ns) return fault();
        duty_ns = d;
        duty_history.push_back(d);
        return true;
    }
    bool setEnabled(bool e) override {
        if (fail) return fault();
        is_enabled = e;
        return true;
    }
    uint32_t periodNs() const override { return period_ns; }
    uint32_t dutyNs() const override { return duty_ns; }
    bool enabled() const override { return is_enabled; }
    uint64_t writeErrors() const override { return errors; }

    uint32_t period_ns = 0, duty_ns = 0;
    bool is_enabled = false;
    bool fail = false;
    uint64_t errors = 0;
    std::vector<uint32_t> duty_history;  // every accepted duty write, in order

  private:
    bool fault() {
        ++errors;
        return false;
    }
};

class FakeAdc final : public hal::AdcChannel {
  public:
    bool readVolts(double& v) override {
        if (fail) return false;
        v = volts;
        return true;
    }
    bool lastAtRail() const override { return at_rail; }
    double volts = 0.0;
    bool at_rail = false;
    bool fail = false;
};

}  // namespace snomote::drivers
