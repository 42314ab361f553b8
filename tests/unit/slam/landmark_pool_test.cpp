#include "snomote/slam/landmark_pool.h"

#include <gtest/gtest.h>

namespace snomote::slam {
namespace {

TEST(LandmarkPool, AllocatesUntilFullAndReusesReleasedSlots) {
    LandmarkPool pool(3);
    const uint32_t a = pool.allocate(), b = pool.allocate(), c = pool.allocate();
    EXPECT_NE(a, b);
    EXPECT_NE(b, c);
    EXPECT_EQ(pool.used(), 3u);
    EXPECT_EQ(pool.allocate(), LandmarkPool::kNone);
    pool.release(b);
    EXPECT_EQ(pool.used(), 2u);
    EXPECT_EQ(pool.allocate(), b);
}

TEST(LandmarkPool, CopyOnWriteOnlyWhenShared) {
    LandmarkPool pool(4);
    const uint32_t a = pool.allocate();
    pool[a].y = Eigen::Vector3d(1, 2, 3);
    pool[a].id = 7;
    EXPECT_EQ(pool.makeUnique(a), a);  // sole holder writes in place
    pool.retain(a);                    // a second particle shares it
    EXPECT_EQ(pool[a].refs, 2u);
    const uint32_t copy = pool.makeUnique(a);
    ASSERT_NE(copy, a);
    EXPECT_EQ(pool[a].refs, 1u);
    EXPECT_EQ(pool[copy].refs, 1u);
    EXPECT_EQ(pool[copy].id, 7u);
    pool[copy].y[0] = 9;
    EXPECT_EQ(pool[a].y[0], 1.0);  // the other holder is untouched
    EXPECT_EQ(pool.used(), 2u);
    pool.release(a);
    pool.release(copy);
    EXPECT_EQ(pool.used(), 0u);
}

TEST(LandmarkPool, CopyFailsCleanlyWhenFull) {
    LandmarkPool pool(1);
    const uint32_t a = pool.allocate();
    pool.retain(a);
    EXPECT_EQ(pool.makeUnique(a), LandmarkPool::kNone);
    EXPECT_EQ(pool[a].refs, 2u);
}

}  // namespace
}  // namespace snomote::slam
