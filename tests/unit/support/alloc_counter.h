#pragma once
// Counts heap allocations made by the calling thread while counting is on: every operator new
// and (outside sanitizer builds) every malloc-family call of the process, libraries included,
// by interposing them in the test binary. Under ASan the sanitizer's allocation hook is used.
//
//   AllocCounter counter;        // starts counting on this thread
//   ... code under test ...
//   EXPECT_EQ(counter.count(), 0u);

#include <cstdint>

namespace snomote::test {

class AllocCounter {
public:
    AllocCounter();
    ~AllocCounter();
    AllocCounter(const AllocCounter&) = delete;
    AllocCounter& operator=(const AllocCounter&) = delete;
    uint64_t count() const;
    // Size of the largest allocation seen, to help find the culprit.
    uint64_t largest() const;
};

// True when this build counts malloc as well as operator new.
bool countsMalloc();

}  // namespace snomote::test
