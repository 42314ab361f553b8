// The loop allocates nothing on the heap once warmed up (DESIGN.md "Memory and time"). Every
// stage the daemon wires for the simulator config runs here; a stage that allocates per tick
// fails this test.
#include <gtest/gtest.h>

#include "daemon.h"
#include "support/alloc_counter.h"

using namespace snomote;

namespace {

TEST(AllocCounterTest, SeesAllocations) {
    test::AllocCounter counter;
    // The empty asm statements keep the compiler from eliding the pairs.
    auto* p = new int(3);
    asm volatile("" : : "g"(p) : "memory");
    delete p;
    void* q = std::malloc(100);
    asm volatile("" : : "g"(q) : "memory");
    std::free(q);
    EXPECT_GE(counter.count(), test::countsMalloc() ? 2u : 1u);
}

TEST(NoAllocTest, SteadyStateTicksDoNotAllocate) {
    core::Config cfg;
    core::ConfigError err;
    ASSERT_TRUE(core::loadConfig(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml", cfg, err))
        << err.message;
    daemon::SignalFlags flags;
    daemon::Options opt;
    daemon::Daemon d(cfg, opt, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    ASSERT_TRUE(d.runTicks(50));  // warm-up: first frames, first fixes, lazily sized buffers
    uint64_t allocations = 0, largest = 0;
    {
        test::AllocCounter counter;
        d.runTicks(300);
        allocations = counter.count();
        largest = counter.largest();
    }
    EXPECT_EQ(allocations, 0u) << "largest allocation " << largest << " bytes";
    EXPECT_EQ(d.scheduler().totals().ticks_run, 350u);
    d.finish();
}

}  // namespace
