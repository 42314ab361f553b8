#include "snomote/core/log.h"

#include <gtest/gtest.h>

using namespace snomote::core;

namespace {

TEST(LogTest, RateLimiterHoldsBackRepeatsAndCountsThem) {
    LogRateLimiter rl;
    uint64_t held = 99;
    EXPECT_TRUE(rl.allow(60'000'000'000, held));  // first line always prints
    EXPECT_EQ(held, 0u);
    for (int i = 0; i < 5; ++i) EXPECT_FALSE(rl.allow(60'000'000'000, held));
    // An interval of 0 lets the next line through and reports the five held back.
    EXPECT_TRUE(rl.allow(0, held));
    EXPECT_EQ(held, 5u);
}

TEST(LogTest, ParsesSeverities) {
    Severity s{};
    EXPECT_TRUE(parseSeverity("warning", s));
    EXPECT_EQ(s, Severity::Warning);
    EXPECT_FALSE(parseSeverity("loud", s));
}

TEST(LogTest, LevelFiltersAndLongLinesAreTruncatedNotOverflowed) {
    const Severity old = logLevel();
    setLogLevel(Severity::Error);
    SNOMOTE_INFO("test", "not printed");
    setLogLevel(Severity::Debug);
    const std::string huge(5000, 'x');
    SNOMOTE_DEBUG("test", "long line %s", huge.c_str());  // must not crash (ASan checks)
    for (int i = 0; i < 3; ++i) SNOMOTE_LOG_EVERY(3600, Info, "test", "repeated line %d", i);
    setLogLevel(old);
}

}  // namespace
