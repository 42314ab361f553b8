#include "snomote/slam/landmark_pool.h"

namespace snomote::slam {

LandmarkPool::LandmarkPool(uint32_t capacity) : slots_(capacity), free_(capacity) {
    // Lowest slots on top of the stack, so a fresh pool fills from slot 0 (easier to debug).
    for (uint32_t i = 0; i < capacity; ++i) free_[i] = capacity - 1 - i;
    free_count_ = capacity;
}

uint32_t LandmarkPool::allocate() {
    if (free_count_ == 0) return kNone;
    const uint32_t slot = free_[--free_count_];
    slots_[slot].refs = 1;
    return slot;
}

void LandmarkPool::release(uint32_t slot) {
    if (--slots_[slot].refs == 0) free_[free_count_++] = slot;
}

uint32_t LandmarkPool::makeUnique(uint32_t slot) {
    if (slots_[slot].refs == 1) return slot;
    const uint32_t copy = allocate();
    if (copy == kNone) return kNone;
    slots_[copy] = slots_[slot];
    slots_[copy].refs = 1;
    --slots_[slot].refs;  // it had more than one holder, so it stays allocated
    return copy;
}

}  // namespace snomote::slam
