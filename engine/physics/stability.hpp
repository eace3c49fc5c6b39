#pragma once
// Leap-frog stability of a grain from the stiffness of its actual contacts, shared by the
// backends (the CPU backend evaluates it at every stability check; see
// docs/speed_accuracy.md for the derivation and the measured boundary).
//
// One contact linearised about its overlap delta is a spring k = dF_n/d delta =
// E sqrt(Rbar delta) (the tangent stiffness of the Hertz law) in parallel with a dashpot
// c = gamma_n k (the law's damping term is gamma_n E sqrt(Rbar delta) v_n). Leap-frog with
// the damping evaluated at the lagging half-step velocity, as here, maps
// (x, dt v) -> [[1 - a, 1 - b], [-a, 1 - b]] (x, dt v) with a = dt^2 k/m, b = dt c/m; both
// eigenvalues lie inside the unit circle (Jury) if and only if a + 2 b < 4, i.e.
//     dt (dt + 2 gamma_n) k / m < 4.
// For a grain with several contacts and its neighbours held still, k is the sum of its
// contacts' stiffnesses along the worst direction (at most the plain sum): the "stability
// number" dt sum_c[k_c (dt + 2 gamma_c)] / (4 m) reaching 1 says the step no longer
// resolves that grain's stiffest normal mode, and the integration will pump energy into it.
#include "engine/core/hd.hpp"
#include "engine/physics/contact_law.hpp"

namespace engine {

// One contact's term k (dt + 2 gamma_n) of the sum above [N s / m]; k is the contact's
// ContactForce::stiffness (the tangent stiffness hertz_stiffness()).
TUMBLER_HD double stability_term(double stiffness, double damping, double dt) {
  return stiffness * (dt + 2.0 * damping);
}

// dt * sum_c[k_c (dt + 2 gamma_c)] / (4 m): below 1 the grain's stiffest normal mode (its
// neighbours held still) is integrated stably, at or above 1 it grows step by step.
TUMBLER_HD double leapfrog_stability_number(double term_sum, double inv_mass, double dt) {
  return 0.25 * dt * term_sum * inv_mass;
}

}  // namespace engine
