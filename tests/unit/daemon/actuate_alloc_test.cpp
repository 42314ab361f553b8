// After warm-up, a tick of the actuate stage (failsafe evaluation, motor and servo writes
// through sysfs, heartbeat) performs no heap allocation (DESIGN.md "Memory and time").
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "../drivers/temp_tree.h"
#include "actuate.h"
#include "snomote/drivers/fake_hal.h"
#include "snomote/drivers/sysfs_pwm.h"

namespace {
std::atomic<uint64_t> g_allocations{0};
}

void* operator new(std::size_t n) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}

namespace {

using namespace snomote;

class FixedBus final : public hal::CanBus {
  public:
    bool send(const hal::CanFrame& f) override {
        last = f;
        ++sent;
        return true;
    }
    bool receive(hal::CanFrame&) override { return false; }
    hal::CanFrame last;
    uint64_t sent = 0;
};

TEST(ActuateStage, SteadyStateTicksDoNotAllocate) {
    test::TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0);
    t.makePwmChannel(0, 1);
    core::Config cfg;
    cfg.actuators.backend = "sim";  // devices supplied below: the real sysfs PWM driver
    cfg.actuators.arm_at_start = true;
    cfg.failsafe.watchdog_missed_periods = 0;
    drivers::SysfsPwmOptions o;
    o.sysfs_dir = t.root();
    std::string err;
    daemon::ActuateStage::SimIo io;
    o.channel = 0;
    io.outputs.motor_pwm = drivers::SysfsPwm::open(o, err);
    o.channel = 1;
    io.outputs.servo_pwm = drivers::SysfsPwm::open(o, err);
    ASSERT_TRUE(io.outputs.motor_pwm && io.outputs.servo_pwm) << err;
    io.outputs.motor_direction = std::make_unique<drivers::FakeGpioLine>();
    io.outputs.motor_enable = std::make_unique<drivers::FakeGpioLine>();
    auto bus = std::make_unique<FixedBus>();
    FixedBus* b = bus.get();
    io.can = std::move(bus);
    auto stage = daemon::ActuateStage::create(cfg, 100'000'000, err, &io);
    ASSERT_TRUE(stage) << err;

    msg::DriveCommand cmd;
    drivers::FailsafeInputs in;
    in.position_valid = true;
    in.position_sigma_m = 3.0;
    in.speed_valid = true;
    in.speed_mps = 1.0;
    in.battery_valid = true;
    in.battery_v = 7.4;
    int64_t now = 0;
    auto tick = [&](int i) {
        cmd.motor_duty = (i / 30) % 2 == 0 ? 0.9 : -0.6;  // reversals: brake-through-zero path
        cmd.steering_deg = (i % 20) - 10.0;
        in.position_sigma_m = (i / 50) % 2 == 0 ? 3.0 : 80.0;  // a failsafe begins and clears
        stage->tick(now += 100'000'000, cmd, &in);
    };
    for (int i = 0; i < 10; ++i) tick(i);  // warm-up
    const uint64_t before = g_allocations.load();
    ASSERT_GT(before, 0u) << "the counting operator new is in use";
    for (int i = 10; i < 400; ++i) tick(i);
    EXPECT_EQ(g_allocations.load() - before, 0u);
    EXPECT_EQ(b->sent, 400u);
    EXPECT_NE(t.read("pwmchip0/pwm0/duty_cycle"), "0\n") << "still driving (in reverse)";
    EXPECT_LT(stage->actuators().appliedDuty(), 0.0);
}

}  // namespace
