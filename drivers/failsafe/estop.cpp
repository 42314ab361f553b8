#include "snomote/drivers/estop.h"

namespace snomote::drivers {

EStop::Event EStop::poll(int64_t now_ns) {
    bool active = true;
    if (!line_.get(active)) {
        read_errors_.fetch_add(1, std::memory_order_relaxed);
        active = true;  // cannot tell: fail safe
    }
    const bool was = pressed_.load(std::memory_order_relaxed);
    if (active) {
        released_since_ns_ = -1;
        if (!was) {
            pressed_.store(true, std::memory_order_release);
            presses_.fetch_add(1, std::memory_order_relaxed);
            return Event::Pressed;
        }
        return Event::None;
    }
    if (!was) return Event::None;
    if (released_since_ns_ < 0) released_since_ns_ = now_ns;
    if (now_ns - released_since_ns_ >= debounce_ns_) {
        pressed_.store(false, std::memory_order_release);
        released_since_ns_ = -1;
        return Event::Released;
    }
    return Event::None;
}

uint32_t StatusLed::pattern(State state) {
    switch (state) {
        case State::Disarmed:
            return 0x003FFu;  // slots 0..9 on
        case State::Armed:
            return 0xFFFFFu;  // all 20
        case State::Failsafe:
            return 0x55555u;  // every other slot
        case State::EStop:
            return 0x00005u;  // slots 0 and 2
        case State::Fault:
            return 0x00001u;  // slot 0
    }
    return 0;
}

bool StatusLed::level(State state, int64_t now_ns) {
    constexpr int64_t kSlotNs = 100'000'000;
    const int64_t slot = (now_ns / kSlotNs) % 20;
    return (pattern(state) >> slot) & 1u;
}

bool StatusLed::update(State state, int64_t now_ns) {
    const bool want = level(state, now_ns);
    if (known_ && want == lit_) return true;
    known_ = line_.set(want);
    lit_ = want;
    return known_;
}

}  // namespace snomote::drivers
