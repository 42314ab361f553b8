// The whole daemon in the lockstep simulator: a short mission from base camp to a goal, with
// the real NMEA parser, FastSLAM, DAMN goal pursuit, motor and servo logic and science log.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>

#include "daemon.h"
#include "snomote/sim/world.h"

using namespace snomote;

namespace {

TEST(MissionRunTest, ReachesTheGoalAndLogsPositionsWithinTheLocalizerError) {
    core::Config cfg;
    core::ConfigError err;
    ASSERT_TRUE(core::loadConfig(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml", cfg, err))
        << err.message;
    char tmpl[] = "/tmp/snomote-mission-test-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    cfg.record.dir = tmpl;
    cfg.record.enabled = true;
    cfg.sim.goal_east_m = 60.0;  // a short leg of the rolling-hills site
    cfg.sim.goal_north_m = 15.0;
    cfg.sim.camera_rate_hz = 0.1;
    cfg.mission.exit_after_arrival_s = 5.0;
    daemon::SignalFlags flags;
    daemon::Daemon d(cfg, daemon::Options{}, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    sim::World& world = *d.simWorld();
    double err2 = 0.0;
    int n = 0;
    bool arrived = false;
    for (int tick = 0; tick < 3000 && d.runTicks(1); ++tick) {
        Eigen::Vector3d est;
        if (d.estimatedPositionEnu(est)) {
            err2 += (est - world.pose().position_enu).head<2>().squaredNorm();
            ++n;
        }
        arrived = arrived || std::string(d.stateName()) == "arrived";
    }
    d.finish();
    EXPECT_TRUE(arrived);
    ASSERT_GT(n, 100);
    const double rmse = std::sqrt(err2 / n);
    // The simulator's GPS has 4.1 m sigma per axis (5.8 m horizontal): fusing it with the
    // motion model must do better than a single fix.
    EXPECT_LT(rmse, 4.0) << "localizer RMSE " << rmse << " m";
    EXPECT_LT((world.pose().position_enu.head<2>() - world.goalEnu()).norm(),
              cfg.mission.arrival_radius_m + 3.0 * rmse);
    // The science log got a row per sample with a position.
    std::ifstream csv(std::string(tmpl) + "/science-2009-05-20-000.csv");
    std::string line;
    int rows = 0;
    while (std::getline(csv, line)) ++rows;
    EXPECT_GT(rows, 50);
    std::system((std::string("rm -rf ") + tmpl).c_str());
}

}  // namespace
