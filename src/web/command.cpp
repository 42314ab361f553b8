#include "snomote/web/command.h"

#include <cstring>

namespace snomote::web {

const char* commandName(CommandKind k) {
    switch (k) {
        case CommandKind::Arm:
            return "arm";
        case CommandKind::Disarm:
            return "disarm";
        case CommandKind::Hold:
            return "hold";
        case CommandKind::Resume:
            return "resume";
        case CommandKind::SetGoal:
            return "goal";
    }
    return "?";
}

bool parseCommandName(const char* name, size_t len, CommandKind& out) {
    for (CommandKind k : {CommandKind::Arm, CommandKind::Disarm, CommandKind::Hold,
                          CommandKind::Resume, CommandKind::SetGoal}) {
        const char* n = commandName(k);
        if (std::strlen(n) == len && std::memcmp(n, name, len) == 0) {
            out = k;
            return true;
        }
    }
    return false;
}

bool CommandQueue::push(Command& cmd) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (count_ == kCapacity) return false;
    cmd.id = next_id_++;
    ring_[(head_ + count_) % kCapacity] = cmd;
    ++count_;
    return true;
}

bool CommandQueue::tryPop(Command& out) {
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock() || count_ == 0) return false;
    out = ring_[head_];
    head_ = (head_ + 1) % kCapacity;
    --count_;
    return true;
}

size_t CommandQueue::size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
}

}  // namespace snomote::web
