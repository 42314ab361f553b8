// The web server's guards: constant-time token comparison, the Host check, the per-client rate
// limiter and the command queue.
#include <gtest/gtest.h>

#include <string>

#include "snomote/web/command.h"
#include "snomote/web/security.h"

using namespace snomote::web;

namespace {

TEST(ConstantTimeEqualsTest, MatchesOnlyTheSameBytes) {
    EXPECT_TRUE(constantTimeEquals("s3cret-token", "s3cret-token"));
    EXPECT_FALSE(constantTimeEquals("S3cret-token", "s3cret-token"));   // first byte differs
    EXPECT_FALSE(constantTimeEquals("s3cret-tokeN", "s3cret-token"));   // last byte differs
    EXPECT_FALSE(constantTimeEquals("s3cret-toke", "s3cret-token"));    // a prefix
    EXPECT_FALSE(constantTimeEquals("s3cret-token!", "s3cret-token"));  // longer
    // The secret repeated is still not the secret: the lengths must agree.
    EXPECT_FALSE(constantTimeEquals("abab", "ab"));
    EXPECT_FALSE(constantTimeEquals("", "s3cret-token"));
    EXPECT_TRUE(constantTimeEquals(std::string("a\0b", 3), std::string("a\0b", 3)));
    EXPECT_FALSE(constantTimeEquals(std::string("a\0c", 3), std::string("a\0b", 3)));
}

TEST(ConstantTimeEqualsTest, AnEmptySecretMatchesNothing) {
    EXPECT_FALSE(constantTimeEquals("", ""));
    EXPECT_FALSE(constantTimeEquals("x", ""));
}

TEST(HostAllowedTest, LiteralsAndLocalhostPassWithoutAList) {
    EXPECT_TRUE(hostAllowed("", ""));  // no Host header: not a browser
    EXPECT_TRUE(hostAllowed("127.0.0.1:8080", ""));
    EXPECT_TRUE(hostAllowed("192.168.4.1", ""));  // the rover's address on its own network
    EXPECT_TRUE(hostAllowed("[::1]:9000", ""));
    EXPECT_TRUE(hostAllowed("[fe80::1]", ""));
    EXPECT_TRUE(hostAllowed("localhost:9000", ""));  // ssh -L 9000:127.0.0.1:8080
    EXPECT_TRUE(hostAllowed("LocalHost", ""));
    EXPECT_TRUE(hostAllowed("localhost.", ""));
    EXPECT_TRUE(hostAllowed("view.localhost:80", ""));
}

TEST(HostAllowedTest, OtherNamesOnlyWhenListed) {
    // A DNS-rebinding page keeps its own name in Host.
    EXPECT_FALSE(hostAllowed("attacker.example:8080", ""));
    EXPECT_FALSE(hostAllowed("localhost.attacker.example", ""));
    EXPECT_FALSE(hostAllowed("notlocalhost", ""));
    EXPECT_FALSE(hostAllowed("127.0.0.1.attacker.example", ""));
    EXPECT_FALSE(hostAllowed("rover.local", "rover.lan"));
    EXPECT_TRUE(hostAllowed("rover.local:8080", "rover.lan, ROVER.local"));
    EXPECT_TRUE(hostAllowed("Rover.Local", " rover.local "));
    EXPECT_TRUE(hostAllowed("anything.example", "rover.local,*"));
    EXPECT_FALSE(hostAllowed("rover", "rover.local,,"));
}

TEST(HostAllowedTest, MalformedHostsAreRefused) {
    EXPECT_FALSE(hostAllowed(":8080", "*"));
    EXPECT_FALSE(hostAllowed("localhost:", ""));
    EXPECT_FALSE(hostAllowed("localhost:80a", ""));
    EXPECT_FALSE(hostAllowed("localhost:123456", ""));
    EXPECT_FALSE(hostAllowed("[::1", ""));
    EXPECT_FALSE(hostAllowed("[::1]x", ""));
    EXPECT_FALSE(hostAllowed("[attacker.example]", ""));
    EXPECT_FALSE(hostAllowed("::1", ""));  // an IPv6 literal needs its brackets
}

constexpr int64_t kSecond = 1'000'000'000;

TEST(RateLimiterTest, BurstThenSustainedRate) {
    RateLimiter limiter(2.0, 5.0);  // 2 per second, 5 at once
    int64_t t = 100 * kSecond;
    for (int i = 0; i < 5; ++i) EXPECT_TRUE(limiter.allow("127.0.0.1", t)) << i;
    EXPECT_FALSE(limiter.allow("127.0.0.1", t));
    EXPECT_FALSE(limiter.allow("127.0.0.1", t + kSecond / 4));  // half a token back
    t += kSecond / 2;                                           // one token back
    EXPECT_TRUE(limiter.allow("127.0.0.1", t));
    EXPECT_FALSE(limiter.allow("127.0.0.1", t));
    // A long pause refills to the burst, not beyond.
    t += 3600 * kSecond;
    for (int i = 0; i < 5; ++i) EXPECT_TRUE(limiter.allow("127.0.0.1", t)) << i;
    EXPECT_FALSE(limiter.allow("127.0.0.1", t));
}

TEST(RateLimiterTest, ClientsHaveTheirOwnBuckets) {
    RateLimiter limiter(1.0, 2.0);
    const int64_t t = 5 * kSecond;
    EXPECT_TRUE(limiter.allow("10.0.0.1", t));
    EXPECT_TRUE(limiter.allow("10.0.0.1", t));
    EXPECT_FALSE(limiter.allow("10.0.0.1", t));
    EXPECT_TRUE(limiter.allow("10.0.0.2", t));
    EXPECT_EQ(limiter.clients(), 2u);
}

TEST(RateLimiterTest, AFullTableForgetsTheLongestSilentClient) {
    RateLimiter limiter(1.0, 1.0);
    for (size_t i = 0; i < RateLimiter::kMaxClients; ++i)
        EXPECT_TRUE(limiter.allow("10.0.0." + std::to_string(i), static_cast<int64_t>(i)));
    EXPECT_FALSE(limiter.allow("10.0.0.5", 100));    // still known, bucket empty
    EXPECT_TRUE(limiter.allow("192.168.1.1", 200));  // evicts 10.0.0.0, the oldest
    EXPECT_EQ(limiter.clients(), RateLimiter::kMaxClients);
    EXPECT_FALSE(limiter.allow("10.0.0.5", 300));
    EXPECT_TRUE(limiter.allow("10.0.0.0", 400));  // forgotten: back with a full bucket
}

TEST(CommandQueueTest, FifoWithIdsAndBoundedCapacity) {
    CommandQueue q;
    Command out;
    EXPECT_FALSE(q.tryPop(out));
    for (size_t i = 0; i < CommandQueue::kCapacity; ++i) {
        Command c;
        c.kind = i % 2 ? CommandKind::Hold : CommandKind::Resume;
        c.lat_deg = static_cast<double>(i);
        ASSERT_TRUE(q.push(c));
        EXPECT_EQ(c.id, i + 1);
    }
    Command extra;
    EXPECT_FALSE(q.push(extra));
    EXPECT_EQ(q.size(), CommandQueue::kCapacity);
    for (size_t i = 0; i < CommandQueue::kCapacity; ++i) {
        ASSERT_TRUE(q.tryPop(out));
        EXPECT_EQ(out.id, i + 1);
        EXPECT_EQ(out.lat_deg, static_cast<double>(i));
    }
    EXPECT_FALSE(q.tryPop(out));
}

TEST(CommandQueueTest, Names) {
    CommandKind k{};
    ASSERT_TRUE(parseCommandName("goal", 4, k));
    EXPECT_EQ(k, CommandKind::SetGoal);
    ASSERT_TRUE(parseCommandName("disarm", 6, k));
    EXPECT_EQ(k, CommandKind::Disarm);
    EXPECT_FALSE(parseCommandName("arms", 4, k));
    EXPECT_FALSE(parseCommandName("ar", 2, k));
    EXPECT_STREQ(commandName(CommandKind::Arm), "arm");
}

}  // namespace
