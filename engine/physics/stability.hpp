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
// A bed is many such springs coupled: its linearised normal dynamics are M x'' = -K x,
// and with one damping time gamma the step resolves every mode if
// dt (dt + 2 gamma) lambda_max(M^-1 K) < 4. By Gershgorin's theorem (in block form: a
// contact's 3x3 block k n n^T has norm k) lambda_max is at most the largest row sum of
// M^-1 K, and grain i's row holds its contacts' stiffnesses on the diagonal and each
// partner grain's again off it: lambda_max <= max_i (sum_walls k + 2 sum_pairs k) / m_i.
// Hence the "stability number" of a grain,
//     S = dt [sum_walls k_c (dt + 2 gamma_w) + 2 sum_pairs k_c (dt + 2 gamma_p)] / (4 m);
// with one damping time (gamma_w = gamma_p, both 1e-5 s by default) S < 1 on every grain
// resolves every normal mode of the bed; with two, weighting each contact by its own type's
// dt + 2 gamma is the same bound applied by analogy, not proved. It is exact for a grain on
// a wall (one contact) and for two equal free grains in a collision (their relative
// motion has the reduced mass m/2), and it over-reads dense beds, whose contacts point in
// many directions. Counting each pair once, as if the partners were held still (the
// number until 2026-12-16), under-read the colliding pair by 2x and a
// grain stacked on a grain on the wall by 1.2x. The tangential springs are not in S.
#include "engine/core/hd.hpp"
#include "engine/physics/contact_law.hpp"

namespace engine {

// One contact's term k (dt + 2 gamma_n) of the sum above [N s / m]; k is the contact's
// ContactForce::stiffness (the tangent stiffness hertz_stiffness()).
TUMBLER_HD double stability_term(double stiffness, double damping, double dt) {
  return stiffness * (dt + 2.0 * damping);
}

// dt * sum_c[k_c (dt + 2 gamma_c)] / (4 m) of a sum of contact terms.
TUMBLER_HD double leapfrog_stability_number(double term_sum, double inv_mass, double dt) {
  return 0.25 * dt * term_sum * inv_mass;
}

// A grain's stability number S above (below 1: every mode resolved) from the sums of its
// pair and wall contacts' stiffnesses and each type's dt + 2 gamma_n (stability_term(1,
// ...)); both backends call this, so their numbers agree bit for bit.
TUMBLER_HD double grain_stability_number(double pair_stiffness, double wall_stiffness, double lag_pair,
                                         double lag_wall, double inv_mass, double dt) {
  return leapfrog_stability_number(2.0 * pair_stiffness * lag_pair + wall_stiffness * lag_wall, inv_mass, dt);
}

}  // namespace engine
