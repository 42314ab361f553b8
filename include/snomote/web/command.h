#pragma once
// Operator commands from the web server to the loop: a fixed-capacity queue. The server's
// threads push (they may wait for the lock); the loop pops between ticks with try_lock, so it
// never waits for the server and never allocates.

#include <array>
#include <cstddef>
#include <cstdint>
#include <mutex>

namespace snomote::web {

enum class CommandKind : uint8_t { Arm, Disarm, Hold, Resume, SetGoal };
// "arm", "disarm", "hold", "resume", "goal" (also the URL path /command/<name>).
const char* commandName(CommandKind k);
// Parses one of those names; false when it is none of them.
bool parseCommandName(const char* name, size_t len, CommandKind& out);

struct Command {
    uint64_t id = 0;  // assigned by push(), from 1
    CommandKind kind = CommandKind::Hold;
    double lat_deg = 0.0;  // SetGoal only (WGS84)
    double lon_deg = 0.0;
};

class CommandQueue {
  public:
    static constexpr size_t kCapacity = 16;

    // Server side. Gives the command its id; false when the queue is full (nothing queued).
    bool push(Command& cmd);
    // Loop side: the oldest command, or false when the queue is empty or the server holds
    // the lock right now (the command is then taken on a later call). Never blocks.
    bool tryPop(Command& out);
    // Queued commands (approximate while the server pushes).
    size_t size() const;

  private:
    mutable std::mutex mutex_;
    std::array<Command, kCapacity> ring_{};
    size_t head_ = 0, count_ = 0;
    uint64_t next_id_ = 1;
};

}  // namespace snomote::web
