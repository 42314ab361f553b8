#pragma once
// The simulated rover's outputs as the drivers' ActuatorHardware, so the daemon's real motor
// and servo logic (drivers/motor) drives the simulator exactly as it drives the rover.

#include <memory>

#include "snomote/drivers/actuators.h"
#include "snomote/hal/adc.h"
#include "snomote/hal/camera.h"
#include "snomote/hal/serial.h"

namespace snomote::sim {
class World;
}

namespace snomote::daemon {

// Borrowing wrappers around the world's PWM channels and GPIO lines (the world outlives them).
drivers::ActuatorHardware simActuatorHardware(sim::World& world);

// Owning handles that forward to a device the world owns, for the drivers that take ownership
// of their port, channel or camera (GpsReceiver, WeatherSensors, the vision stage).
std::unique_ptr<hal::SerialPort> borrowSerial(hal::SerialPort& port);
std::unique_ptr<hal::AdcChannel> borrowAdc(hal::AdcChannel& channel);
std::unique_ptr<hal::Camera> borrowCamera(hal::Camera& camera);

}  // namespace snomote::daemon
