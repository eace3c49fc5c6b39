#pragma once
// Host entry point to the contact law compiled for the GPU (engine/physics/*.hpp through
// nvcc). It exists so that tests can check that the device evaluates exactly what the
// CPU reference does; the CUDA backend uses the same headers.
#include <string>
#include <vector>

#include "engine/physics/contact_law.hpp"

namespace engine::cuda {

// True when a CUDA device can be used (a driver and at least one device).
bool device_available(std::string* why_not = nullptr);

// Evaluates contact_force(p, k[c], dt, history[c]) for every c on the device; returns the
// forces and updates history in place. Throws std::runtime_error naming the failed call.
std::vector<ContactForce> contact_forces_on_device(const ContactParams& p,
                                                   const std::vector<ContactKinematics>& k,
                                                   double dt, std::vector<Vec3>& history);

}  // namespace engine::cuda
