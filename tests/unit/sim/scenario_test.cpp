// A scenario over a daemon config: the world from the scenario, the camera and the rest from
// the config (snomoted --scenario, snomote-bench mission).
#include "snomote/sim/scenario.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "snomote/core/config.h"

using namespace snomote;

namespace {

const std::string kSource = SNOMOTE_SOURCE_DIR;

TEST(ScenarioTest, NameMeansTheScenariosFolderAndAPathStaysAsGiven) {
    EXPECT_EQ(sim::scenarioPath("crevasse-field"), "config/scenarios/crevasse-field.toml");
    EXPECT_EQ(sim::scenarioPath("mine.toml"), "mine.toml");
    EXPECT_EQ(sim::scenarioPath("/tmp/x"), "/tmp/x");
}

TEST(ScenarioTest, TheWorldComesFromTheScenarioTheCameraAndTheRestFromTheConfig) {
    core::Config daemon_cfg, scenario;
    core::ConfigError err;
    ASSERT_TRUE(core::loadConfig(kSource + "/config/sim.toml", daemon_cfg, err)) << err.message;
    const std::string path = kSource + "/config/scenarios/crevasse-field.toml";
    ASSERT_TRUE(core::loadConfig(path, scenario, err)) << err.message;
    // The two files disagree on both kinds of key, or the test proves nothing.
    ASSERT_NE(daemon_cfg.sim.seed, scenario.sim.seed);
    ASSERT_NE(daemon_cfg.sim.camera_rate_hz, scenario.sim.camera_rate_hz);
    ASSERT_NE(daemon_cfg.slam.map_yaw_sigma_deg_per_sqrt_s, scenario.slam.map_yaw_sigma_deg_per_sqrt_s);

    core::Config cfg = daemon_cfg;
    ASSERT_TRUE(sim::loadScenario(path, cfg, err)) << err.message;
    EXPECT_EQ(cfg.sim.seed, scenario.sim.seed);
    EXPECT_EQ(cfg.sim.goal_east_m, scenario.sim.goal_east_m);
    EXPECT_EQ(cfg.sim.goal_north_m, scenario.sim.goal_north_m);
    EXPECT_EQ(cfg.sim.terrain_size_m, scenario.sim.terrain_size_m);
    EXPECT_TRUE(cfg.sim.enabled);
    EXPECT_EQ(cfg.sim.camera_rate_hz, daemon_cfg.sim.camera_rate_hz);
    EXPECT_EQ(cfg.sim.camera_width_px, daemon_cfg.sim.camera_width_px);
    EXPECT_EQ(cfg.sim.camera_fx_px, daemon_cfg.sim.camera_fx_px);
    EXPECT_EQ(cfg.camera.rate_hz, daemon_cfg.camera.rate_hz);
    EXPECT_EQ(cfg.slam.map_yaw_sigma_deg_per_sqrt_s, daemon_cfg.slam.map_yaw_sigma_deg_per_sqrt_s);
    EXPECT_EQ(cfg.loop.rate_hz, daemon_cfg.loop.rate_hz);
    EXPECT_EQ(cfg.source_path, daemon_cfg.source_path);  // reloads re-read the config file
}

TEST(ScenarioTest, AMissingOrBadScenarioIsAnErrorAndChangesNothing) {
    core::Config cfg;
    cfg.sim.seed = 99;
    core::ConfigError err;
    EXPECT_FALSE(sim::loadScenario("/nonexistent/none.toml", cfg, err));
    EXPECT_NE(err.message.find("/nonexistent/none.toml"), std::string::npos) << err.message;
    EXPECT_EQ(cfg.sim.seed, 99);
    const std::string bad = ::testing::TempDir() + "bad_scenario.toml";
    FILE* f = std::fopen(bad.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("[sim]\nseed = 7\nhills = -3\n", f);
    std::fclose(f);
    EXPECT_FALSE(sim::loadScenario(bad, cfg, err));
    EXPECT_NE(err.message.find("sim.hills"), std::string::npos) << err.message;
    EXPECT_EQ(cfg.sim.seed, 99);
}

}  // namespace
