#pragma once
// A GPIO line through libgpiod 1.6 (Debian 12), requested with consumer "snomoted".

#include <memory>
#include <string>

#include "snomote/hal/gpio.h"

struct gpiod_chip;
struct gpiod_line;

namespace snomote::drivers {

struct GpiodLineOptions {
    std::string chip = "gpiochip0";  // name, /dev path, label or number (gpiod_chip_open_lookup)
    int offset = 0;
    bool output = true;
    bool active_low = false;
    bool initial_active = false;  // outputs: the safe level, driven from the moment of the request
    bool pull_up = false;         // inputs: enable the internal pull-up (kernel >= 5.5)
};

class GpiodLine final : public hal::GpioLine {
  public:
    // Opens the chip and requests the line. Returns nullptr with a message in `error`.
    static std::unique_ptr<GpiodLine> open(const GpiodLineOptions& options, std::string& error);
    ~GpiodLine() override;
    GpiodLine(const GpiodLine&) = delete;
    GpiodLine& operator=(const GpiodLine&) = delete;

    bool set(bool active) override;  // one ioctl; never logs
    bool get(bool& active) override;

  private:
    GpiodLine() = default;
    gpiod_chip* chip_ = nullptr;
    gpiod_line* line_ = nullptr;
    bool output_ = true;
};

}  // namespace snomote::drivers
