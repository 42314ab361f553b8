#pragma once
// The simulated rover's outputs as the drivers' ActuatorHardware, so the daemon's real motor
// and servo logic (drivers/motor) drives the simulator exactly as it drives the rover.

#include <memory>

#include "snomote/drivers/actuators.h"

namespace snomote::sim {
class World;
}

namespace snomote::daemon {

// Borrowing wrappers around the world's PWM channels and GPIO lines (the world outlives them).
drivers::ActuatorHardware simActuatorHardware(sim::World& world);

}  // namespace snomote::daemon
