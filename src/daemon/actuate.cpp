#include "actuate.h"

#include "snomote/core/log.h"
#include "snomote/drivers/gpiod_line.h"

namespace snomote::daemon {
namespace {
constexpr const char* kLog = "actuate";
}

ActuateStage::ActuateStage(const core::Config& cfg)
    : failsafe_(drivers::failsafeParamsFromConfig(cfg)),
      heartbeat_id_(static_cast<uint32_t>(cfg.can.heartbeat_id)) {}

std::unique_ptr<ActuateStage> ActuateStage::create(const core::Config& cfg, int64_t loop_period_ns,
                                                   std::string& error, SimIo* sim) {
    std::unique_ptr<ActuateStage> s(new ActuateStage(cfg));
    // Devices supplied by the caller (the simulator's outputs, or none in replay) replace
    // whatever backend the config names: nothing is opened.
    if (cfg.actuators.backend == "sim" || sim) {
        drivers::ServoParams servo;
        if (!drivers::servoParamsFromConfig(cfg, servo, error)) return nullptr;
        SimIo none;
        SimIo& io = sim ? *sim : none;
        s->actuators_ = std::make_unique<drivers::Actuators>(
            std::move(io.outputs), drivers::motorParamsFromConfig(cfg), servo);
        s->estop_line_ = std::move(io.estop_line);
        s->led_line_ = std::move(io.led_line);
        s->can_ = std::move(io.can);
        if (cfg.actuators.arm_at_start) s->actuators_->arm();
    } else {
        if (!(s->actuators_ = drivers::Actuators::create(cfg, error))) return nullptr;
        drivers::GpiodLineOptions g;
        g.chip = cfg.gpio.chip;
        if (cfg.gpio.estop_line >= 0) {
            g.offset = static_cast<int>(cfg.gpio.estop_line);
            g.output = false;
            g.active_low = true;  // the contact pulls the line to ground when pressed
            g.pull_up = true;
            if (!(s->estop_line_ = drivers::GpiodLine::open(g, error))) return nullptr;
        }
        if (cfg.gpio.led_line >= 0) {
            g.offset = static_cast<int>(cfg.gpio.led_line);
            g.output = true;
            g.active_low = false;
            g.pull_up = false;
            g.initial_active = false;
            if (!(s->led_line_ = drivers::GpiodLine::open(g, error))) return nullptr;
        }
        if (cfg.can.enable && !(s->can_ = drivers::SocketCan::open(cfg.can.interface, {}, error)))
            return nullptr;
    }
    if (s->estop_line_)
        s->estop_ = std::make_unique<drivers::EStop>(*s->estop_line_,
                                                     cfg.gpio.estop_debounce_ms * 1'000'000);
    if (s->led_line_) s->led_ = std::make_unique<drivers::StatusLed>(*s->led_line_);

    if (cfg.failsafe.watchdog_missed_periods > 0 || s->estop_) {
        drivers::Watchdog::Options w;
        w.loop_period_ns = loop_period_ns;
        w.missed_periods = static_cast<int>(cfg.failsafe.watchdog_missed_periods);
        drivers::Actuators* act = s->actuators_.get();
        drivers::EStop* estop = s->estop_.get();
        s->watchdog_ = std::make_unique<drivers::Watchdog>(
            w, [act] { act->neutral(); },
            [act, estop](int64_t now_ns) {
                if (estop && estop->poll(now_ns) == drivers::EStop::Event::Pressed) {
                    act->disarm();
                    SNOMOTE_ERROR(kLog, "e-stop pressed: outputs neutral, disarmed");
                }
            });
    }
    return s;
}

ActuateStage::~ActuateStage() {
    shutdown();
}

void ActuateStage::start() {
    if (watchdog_) watchdog_->start();
}

drivers::StatusLed::State ActuateStage::ledState() const {
    using State = drivers::StatusLed::State;
    if (estop_ && estop_->pressed()) return State::EStop;
    if (actuators_->writeFailures() > 0) return State::Fault;
    if (reaction_ != drivers::Reaction::None || (watchdog_ && watchdog_->stalled()))
        return State::Failsafe;
    return actuators_->armed() ? State::Armed : State::Disarmed;
}

void ActuateStage::tick(int64_t now_ns, const msg::DriveCommand& cmd,
                        const drivers::FailsafeInputs* inputs) {
    if (watchdog_) watchdog_->kick();
    double scale = 1.0;
    reaction_ = drivers::Reaction::None;
    uint32_t causes = 0;
    if (inputs) {
        drivers::FailsafeInputs in = *inputs;
        in.now_ns = now_ns;  // the loop's clock, whatever the producer stamped
        const drivers::FailsafeDecision d = failsafe_.evaluate(in);
        reaction_ = d.reaction;
        scale = d.duty_scale;
        causes = d.active;
    }
    if (reaction_ == drivers::Reaction::Stop) {
        if (actuators_->armed()) {
            actuators_->disarm();
            stopped_by_failsafe_ = true;
        }
    } else if (reaction_ == drivers::Reaction::Hold) {
        actuators_->hold(now_ns);
    } else {
        actuators_->apply(cmd, now_ns, scale);
    }
    if (led_) led_->update(ledState(), now_ns);
    if (can_) {
        drivers::Heartbeat hb;
        const bool estop = estop_ && estop_->pressed();
        hb.state = estop                  ? drivers::Heartbeat::kEStop
                   : !actuators_->armed() ? (stopped_by_failsafe_ ? drivers::Heartbeat::kStopped
                                                                  : drivers::Heartbeat::kDisarmed)
                   : reaction_ != drivers::Reaction::None ? drivers::Heartbeat::kFailsafe
                                                          : drivers::Heartbeat::kArmed;
        hb.counter = heartbeat_counter_++;
        hb.motor_duty = actuators_->appliedDuty();
        hb.steering_deg = actuators_->steeringDeg();
        hb.failsafe_causes = static_cast<uint8_t>(causes);
        if (!can_->send(drivers::encodeHeartbeat(heartbeat_id_, hb))) {
            ++heartbeats_dropped_;
            SNOMOTE_LOG_EVERY(10, Warning, kLog, "CAN heartbeat not sent (%llu dropped)",
                              static_cast<unsigned long long>(heartbeats_dropped_));
        }
    }
}

void ActuateStage::shutdown() {
    if (shut_down_) return;
    shut_down_ = true;
    if (watchdog_) watchdog_->stop();
    if (actuators_) actuators_->disarm();
    SNOMOTE_INFO(kLog, "outputs neutral");
}

}  // namespace snomote::daemon
