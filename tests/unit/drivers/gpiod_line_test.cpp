// The libgpiod implementation against a real chip: a gpio-sim chip (configfs) when one exists.
// The fake (used by every other test) is checked here too.
#include "snomote/drivers/gpiod_line.h"

#include <gtest/gtest.h>

#include <gpiod.h>

#include <string>

#include "snomote/drivers/fake_hal.h"

namespace {

// gpio-sim chips carry labels "gpio-sim.N-nodeM"; find one through libgpiod itself.
std::string findSimChip() {
    std::string found;
    gpiod_chip_iter* it = gpiod_chip_iter_new();
    if (!it) return found;
    gpiod_chip* chip = nullptr;
    gpiod_foreach_chip(it, chip) {
        const std::string label = gpiod_chip_label(chip);
        if (found.empty() && label.rfind("gpio-sim", 0) == 0 && gpiod_chip_num_lines(chip) >= 2)
            found = gpiod_chip_name(chip);
    }
    gpiod_chip_iter_free(it);
    return found;
}

TEST(GpiodLine, RequestsDrivesAndReadsASimulatedLine) {
    const std::string chip = findSimChip();
    if (chip.empty())
        GTEST_SKIP() << "no gpio-sim chip on this host (modprobe gpio-sim and create one in "
                        "configfs to run this test against libgpiod for real)";
    std::string err;
    snomote::drivers::GpiodLineOptions o;
    o.chip = chip;
    o.offset = 0;
    o.output = true;
    o.initial_active = false;
    auto out = snomote::drivers::GpiodLine::open(o, err);
    ASSERT_TRUE(out) << err;
    bool v = true;
    ASSERT_TRUE(out->get(v));
    EXPECT_FALSE(v) << "requested at its safe level";
    ASSERT_TRUE(out->set(true));
    ASSERT_TRUE(out->get(v));
    EXPECT_TRUE(v);

    // The same line cannot be requested twice: the second request reports it.
    auto again = snomote::drivers::GpiodLine::open(o, err);
    EXPECT_FALSE(again);
    EXPECT_NE(err.find("request failed"), std::string::npos) << err;

    o.offset = 1;
    o.output = false;
    o.active_low = true;
    auto in = snomote::drivers::GpiodLine::open(o, err);
    ASSERT_TRUE(in) << err;
    EXPECT_TRUE(in->get(v));
    EXPECT_FALSE(in->set(true)) << "an input cannot be driven";
}

TEST(GpiodLine, ReportsAMissingChip) {
    std::string err;
    snomote::drivers::GpiodLineOptions o;
    o.chip = "/nonexistent/gpiochip99";
    EXPECT_FALSE(snomote::drivers::GpiodLine::open(o, err));
    EXPECT_NE(err.find("/nonexistent/gpiochip99"), std::string::npos) << err;
}

TEST(FakeGpioLine, RecordsAndFails) {
    snomote::drivers::FakeGpioLine line;
    bool v = true;
    EXPECT_TRUE(line.get(v));
    EXPECT_FALSE(v);
    EXPECT_TRUE(line.set(true));
    EXPECT_TRUE(line.active);
    line.fail = true;
    EXPECT_FALSE(line.set(false));
    EXPECT_TRUE(line.active);
    EXPECT_FALSE(line.get(v));
    EXPECT_EQ(line.writes, 2u);
}

}  // namespace
