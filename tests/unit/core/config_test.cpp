#include "snomote/core/config.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <set>
#include <sstream>
#include <toml++/toml.h>

using namespace snomote::core;

namespace {

std::string parseError(const std::string& text) {
    Config cfg;
    ConfigError err;
    EXPECT_FALSE(parseConfig(text, "test.toml", cfg, err)) << text;
    return err.message;
}

TEST(ConfigTest, DefaultsWhenEmpty) {
    Config cfg;
    ConfigError err;
    ASSERT_TRUE(parseConfig("", "empty.toml", cfg, err)) << err.message;
    EXPECT_DOUBLE_EQ(cfg.loop.rate_hz, 10.0);
    EXPECT_EQ(cfg.loop.clock, "monotonic");
    EXPECT_EQ(cfg.source_path, "empty.toml");
}

TEST(ConfigTest, ReadsValuesAndAcceptsIntegersForNumbers) {
    Config cfg;
    ConfigError err;
    ASSERT_TRUE(parseConfig("[loop]\nrate_hz = 20\nclock = \"sim\"\nlock_memory = true\n",
                            "t.toml", cfg, err))
        << err.message;
    EXPECT_DOUBLE_EQ(cfg.loop.rate_hz, 20.0);
    EXPECT_EQ(cfg.loop.clock, "sim");
    EXPECT_TRUE(cfg.loop.lock_memory);
}

// Every error class gives one message naming file, line and key.
TEST(ConfigTest, SyntaxError) {
    EXPECT_EQ(parseError("[loop]\nrate_hz = = 3\n").rfind("test.toml:2: syntax error: ", 0), 0u)
        << parseError("[loop]\nrate_hz = = 3\n");
}

// toml++ 3.3 reaches __builtin_unreachable() on some non-ASCII code points between tokens
// (found by tests/fuzz/config_fuzz), so parseConfig refuses them before toml++ sees them.
TEST(ConfigTest, NonAsciiOnlyInComments) {
    EXPECT_EQ(parseError("\xEF\xBB\xBE"),
              "test.toml:1: non-ASCII character outside a comment (keys and values are ASCII)");
    EXPECT_EQ(parseError("[loop]\nrate_hz = 10.0 \xC3\xA9\n").rfind("test.toml:2: non-ASCII", 0),
              0u);
    Config cfg;
    ConfigError err;
    EXPECT_TRUE(parseConfig("\xEF\xBB\xBF# caf\xC3\xA9 \xEF\xBB\xBE\n"
                            "[loop]\nrate_hz = 20.0 # \xC3\xA9\n",
                            "bom.toml", cfg, err))
        << err.message;
    EXPECT_EQ(cfg.loop.rate_hz, 20.0);
}

TEST(ConfigTest, UnknownKeyWithSuggestion) {
    EXPECT_EQ(parseError("[loop]\n\nrat_hz = 3\n"),
              "test.toml:3: unknown key 'loop.rat_hz' (did you mean 'rate_hz'?)");
}

TEST(ConfigTest, UnknownSection) {
    EXPECT_EQ(parseError("[lop]\nrate_hz = 3\n"),
              "test.toml:1: unknown section [lop] (did you mean 'loop'?)");
    EXPECT_EQ(parseError("rate_hz = 3\n"), "test.toml:1: unknown key 'rate_hz'");
}

TEST(ConfigTest, WrongType) {
    EXPECT_EQ(parseError("[loop]\nrate_hz = \"fast\"\n"),
              "test.toml:2: loop.rate_hz: expected a number");
    EXPECT_EQ(parseError("[loop]\nrealtime_priority = 1.5\n"),
              "test.toml:2: loop.realtime_priority: expected an integer");
    EXPECT_EQ(parseError("[loop]\nlock_memory = 1\n"),
              "test.toml:2: loop.lock_memory: expected a boolean");
    EXPECT_EQ(parseError("[loop]\nclock = 3\n"), "test.toml:2: loop.clock: expected a string");
    EXPECT_EQ(parseError("loop = 3\n"), "test.toml:1: 'loop' must be a section [loop]");
}

TEST(ConfigTest, OutOfRange) {
    EXPECT_EQ(parseError("[loop]\nrate_hz = 5000\n"),
              "test.toml:2: loop.rate_hz: 5000 is out of range [1, 1000]");
    EXPECT_EQ(parseError("[loop]\nrealtime_priority = -1\n"),
              "test.toml:2: loop.realtime_priority: -1 is out of range [0, 99]");
    EXPECT_EQ(parseError("[loop]\nrate_hz = nan\n"),
              "test.toml:2: loop.rate_hz: nan is out of range [1, 1000]");
    EXPECT_EQ(parseError("[loop]\nclock = \"wall\"\n"),
              "test.toml:2: loop.clock: 'wall' is not one of monotonic|sim");
}

TEST(ConfigTest, MissingFile) {
    Config cfg;
    ConfigError err;
    EXPECT_FALSE(loadConfig("/nonexistent/snomoted.toml", cfg, err));
    EXPECT_EQ(err.message, "/nonexistent/snomoted.toml: cannot open: No such file or directory");
}

TEST(ConfigTest, UnreadableFile) {
    Config cfg;
    ConfigError err;
    // A directory opens but cannot be read as a file, even as root.
    EXPECT_FALSE(loadConfig("/tmp", cfg, err));
    EXPECT_EQ(err.message, "/tmp: cannot read: not a regular file");
}

TEST(ConfigTest, ReloadCopiesOnlyReloadableKeys) {
    Config live, fresh;
    ConfigError err;
    ASSERT_TRUE(parseConfig("[loop]\nrate_hz = 10\n[log]\nlevel = \"info\"\n", "a", live, err));
    ASSERT_TRUE(parseConfig("[loop]\nrate_hz = 50\nstats_interval_s = 5\n[log]\nlevel = \"debug\"\n",
                            "b", fresh, err));
    const std::vector<std::string> ignored = applyReload(fresh, live);
    EXPECT_EQ(ignored, std::vector<std::string>{"loop.rate_hz"});
    EXPECT_DOUBLE_EQ(live.loop.rate_hz, 10.0);  // needs a restart
    EXPECT_DOUBLE_EQ(live.loop.stats_interval_s, 5.0);
    EXPECT_EQ(live.log.level, "debug");
}

TEST(ConfigTest, PrintedConfigParsesBackToTheSameValues) {
    Config cfg;
    ConfigError err;
    ASSERT_TRUE(parseConfig("[loop]\nrate_hz = 12.5\nclock = \"sim\"\n", "a", cfg, err));
    const std::string text = formatConfig(cfg);
    Config again;
    ASSERT_TRUE(parseConfig(text, "printed", again, err)) << err.message << "\n" << text;
    const std::string text2 = formatConfig(again);
    EXPECT_EQ(text2.substr(text2.find('\n')), text.substr(text.find('\n')));
}

TEST(ConfigTest, PrintedConfigHidesSecretsUnlessAskedFor) {
    Config cfg;
    ConfigError err;
    ASSERT_TRUE(parseConfig("[web]\ntoken = \"s3cret-token\"\n[camera]\n"
                            "url = \"http://viewer:hunter2@192.168.0.90/mjpg/video.mjpg\"\n",
                            "a", cfg, err))
        << err.message;
    const std::string shown = formatConfig(cfg);
    EXPECT_EQ(shown.find("s3cret-token"), std::string::npos) << shown;
    EXPECT_EQ(shown.find("hunter2"), std::string::npos) << shown;
    EXPECT_NE(shown.find("# token is set (not printed)"), std::string::npos) << shown;
    EXPECT_NE(shown.find("http://viewer:***@192.168.0.90/mjpg/video.mjpg"), std::string::npos) << shown;
    // Read back, the redacted text leaves the token empty (commands off), never a made-up value.
    Config back;
    ASSERT_TRUE(parseConfig(shown, "printed", back, err)) << err.message;
    EXPECT_EQ(back.web.token, "");

    const std::string full = formatConfig(cfg, Secrets::Include);
    Config again;
    ASSERT_TRUE(parseConfig(full, "full", again, err)) << err.message;
    EXPECT_EQ(again.web.token, "s3cret-token");
    EXPECT_EQ(again.camera.url, cfg.camera.url);
    // Unset, the secret is printed as its (empty) value like any other key.
    EXPECT_NE(formatConfig(Config{}).find("\ntoken = ''\n"), std::string::npos);
}

// The shipped files name every key of the schema, and nothing else (unknown keys fail to load).
class ShippedConfigTest : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedConfigTest, CompleteAndValid) {
    const std::string path = std::string(SNOMOTE_SOURCE_DIR) + "/config/" + GetParam();
    Config cfg;
    ConfigError err;
    ASSERT_TRUE(loadConfig(path, cfg, err)) << err.message;
    const toml::table root = toml::parse_file(path);
    std::set<std::string> missing;
    for (const KeySpec& k : configSchema()) {
        const toml::table* sec = root[k.section].as_table();
        if (!sec || !sec->contains(k.key)) missing.insert(std::string(k.section) + "." + k.key);
    }
    EXPECT_TRUE(missing.empty()) << path << " lacks keys (run snomoted --print-config for their "
                                 << "docs and defaults): " << ::testing::PrintToString(missing);
}

INSTANTIATE_TEST_SUITE_P(Files, ShippedConfigTest,
                         ::testing::Values("snomoted.toml", "sim.toml"));

}  // namespace
