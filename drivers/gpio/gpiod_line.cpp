#include "snomote/drivers/gpiod_line.h"

#include <gpiod.h>

#include <cerrno>
#include <cstring>

namespace snomote::drivers {
namespace {
constexpr const char* kConsumer = "snomoted";
}

std::unique_ptr<GpiodLine> GpiodLine::open(const GpiodLineOptions& o, std::string& error) {
    std::unique_ptr<GpiodLine> line(new GpiodLine);
    line->output_ = o.output;
    line->chip_ = gpiod_chip_open_lookup(o.chip.c_str());
    if (!line->chip_) {
        error = "gpio chip '" + o.chip + "': " + std::strerror(errno);
        return nullptr;
    }
    const std::string where = "gpio " + o.chip + " line " + std::to_string(o.offset);
    line->line_ = gpiod_chip_get_line(line->chip_, static_cast<unsigned>(o.offset));
    if (!line->line_) {
        error = where + ": " + std::strerror(errno);
        return nullptr;
    }
    gpiod_line_request_config req{};
    req.consumer = kConsumer;
    req.request_type =
        o.output ? GPIOD_LINE_REQUEST_DIRECTION_OUTPUT : GPIOD_LINE_REQUEST_DIRECTION_INPUT;
    req.flags = (o.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0) |
                (!o.output && o.pull_up ? GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP : 0);
    if (gpiod_line_request(line->line_, &req, o.initial_active ? 1 : 0) != 0) {
        error = where + ": request failed: " + std::strerror(errno);
        line->line_ = nullptr;  // not requested: nothing to release
        return nullptr;
    }
    return line;
}

GpiodLine::~GpiodLine() {
    if (line_) gpiod_line_release(line_);
    if (chip_) gpiod_chip_close(chip_);
}

bool GpiodLine::set(bool active) {
    return output_ && gpiod_line_set_value(line_, active ? 1 : 0) == 0;
}

bool GpiodLine::get(bool& active) {
    const int v = gpiod_line_get_value(line_);
    if (v < 0) return false;
    active = v != 0;
    return true;
}

}  // namespace snomote::drivers
