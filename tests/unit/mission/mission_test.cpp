#include "snomote/mission/mission.h"

#include <gtest/gtest.h>

using namespace snomote::mission;
using Eigen::Vector3d;

namespace {

MissionInput at(double e, double n, bool valid = true) {
    MissionInput in;
    in.position_valid = valid;
    in.position_enu_m = Vector3d(e, n, 0);
    return in;
}

TEST(MissionTest, DrivesThroughWaypointsToArrival) {
    Mission m({Vector3d(10, 0, 0), Vector3d(10, 10, 0)}, 2.0);
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Idle);  // nothing moves until armed
    EXPECT_FALSE(m.motionAllowed());
    ASSERT_TRUE(m.arm("test"));
    m.update(at(0, 0, false));
    EXPECT_EQ(m.state(), State::Armed);  // waits for a position
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Driving);
    EXPECT_TRUE(m.motionAllowed());
    EXPECT_NEAR(m.distanceToTargetM(), 10.0, 1e-12);
    m.update(at(9, 0.5));
    EXPECT_EQ(m.targetIndex(), 1u);
    m.update(at(10, 8.5));
    EXPECT_EQ(m.state(), State::Arrived);
    EXPECT_FALSE(m.motionAllowed());
}

TEST(MissionTest, FailsafeHoldAndResume) {
    Mission m({Vector3d(100, 0, 0)}, 2.0);
    m.arm("t");
    m.update(at(0, 0));
    MissionInput in = at(1, 0);
    in.failsafe_hold = true;
    in.failsafe_cause = "GPS lost";
    m.update(in);
    EXPECT_EQ(m.state(), State::Holding);
    m.update(at(1, 0));
    EXPECT_EQ(m.state(), State::Driving);
    m.update(at(1, 0, false));  // position lost also holds
    EXPECT_EQ(m.state(), State::Holding);
}

TEST(MissionTest, OperatorHoldStaysUntilResumed) {
    Mission m({Vector3d(100, 0, 0)}, 2.0);
    m.arm("t");
    m.update(at(0, 0));
    EXPECT_TRUE(m.hold("operator"));
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Holding);
    EXPECT_TRUE(m.resume("operator"));
    EXPECT_FALSE(m.resume("again"));
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Driving);
}

TEST(MissionTest, FaultOnlyLeftByDisarm) {
    Mission m({Vector3d(100, 0, 0)}, 2.0);
    m.arm("t");
    MissionInput in = at(0, 0);
    in.failsafe_fault = true;
    in.failsafe_cause = "e-stop";
    m.update(in);
    EXPECT_EQ(m.state(), State::Fault);
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Fault);
    EXPECT_FALSE(m.arm("t"));
    EXPECT_TRUE(m.disarm("operator"));
    EXPECT_EQ(m.state(), State::Idle);
}

TEST(MissionTest, NewGoalAfterArrival) {
    Mission m({Vector3d(1, 0, 0)}, 2.0);
    m.arm("t");
    m.update(at(0, 0));
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Arrived);
    m.setGoal(Vector3d(50, 0, 0), "operator");
    EXPECT_EQ(m.state(), State::Armed);
    m.update(at(0, 0));
    EXPECT_EQ(m.state(), State::Driving);
}

TEST(MissionTest, ParsesWaypoints) {
    std::vector<Waypoint> w;
    std::string err;
    ASSERT_TRUE(parseWaypoints(" 58.1,-134.5 ; 58.2,-134.6;", w, err)) << err;
    ASSERT_EQ(w.size(), 2u);
    EXPECT_DOUBLE_EQ(w[1].lon_deg, -134.6);
    EXPECT_TRUE(parseWaypoints("", w, err));
    EXPECT_TRUE(w.empty());
    EXPECT_FALSE(parseWaypoints("58.1;-134.5", w, err));
    EXPECT_EQ(err, "waypoint 1 '58.1' is not 'lat,lon' in degrees");
    EXPECT_FALSE(parseWaypoints("58.1,-134.5; 95,3", w, err));
    EXPECT_FALSE(parseWaypoints("58.1,-134.5x", w, err));
}

}  // namespace
