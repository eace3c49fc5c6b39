#pragma once
// From a resolved Scene to the plain structs the physics headers take, for both backends.
#include "engine/physics/contact_law.hpp"
#include "engine/physics/walls.hpp"
#include "engine/scene.hpp"

namespace engine {

ContactParams contact_params(const ContactSpec& c);
// Particle-wall contacts: the Hertz composite of both compliances in the law's (2/3) E
// form, E = 2 / ((1 - nu_p^2)/Y_p + (1 - nu_w^2)/Y_w), which is Y/(1 - nu^2) when the
// materials agree (SPEC §4). The slip factor takes the particle's nu. Friction, rolling
// friction and damping are the particle-wall values.
ContactParams wall_contact_params(const ContactSpec& particle, const ContactSpec& wall);
WallSet make_wall_set(const Scene& s);  // throws std::invalid_argument past kMaxPlates
double sphere_mass(double density, double radius);

}  // namespace engine
