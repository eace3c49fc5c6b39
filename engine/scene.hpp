#pragma once
// engine::Scene: one fully resolved simulation input. Every value is in SI units and every
// default has been filled in by the scene reader (engine/scene_file.hpp), so the engine
// never guesses. The JSON form of a Scene (scene_to_json) is canonical: the study layer
// hashes it as the cache key.
#include <cstdint>
#include <string>
#include <vector>

namespace engine {

// How baffles are laid out (SPEC §2).
enum class Arrangement { None, Alternate, Traditional, Custom };

// One flat rectangular plate in the drum frame: the plane through the z axis at angle
// phi, radially spanning [r_inner, r_outer], axially [z_begin, z_end].
struct Plate {
  double phi = 0.0;
  double r_inner = 0.0;
  double r_outer = 0.0;
  double z_begin = 0.0;
  double z_end = 0.0;
};

struct DrumSpec {
  double radius = 0.05;  // R [m]
  double length = 0.10;  // L [m]
  double omega = 3.141592653589793;  // [rad/s], counter-clockwise seen from +z
};

struct BaffleSpec {
  Arrangement arrangement = Arrangement::Alternate;
  int count = 4;                       // N_b
  double length_ratio = 0.75;          // L_b / L
  double width_ratio = 5.0 / 6.0;      // W_b / R
  double thickness = 0.0;              // t_b [m]; 0 = two-sided thin plate
  double phase = 0.0;                  // phi_0 [rad]
  std::vector<Plate> plates;           // resolved plate list (all arrangements)
};

// Parameters of one contact type (particle-particle or particle-wall), SPEC §4.
struct ContactSpec {
  double youngs_modulus = 2e7;   // Y [Pa]
  double poisson_ratio = 0.3;    // nu
  double friction = 0.3;         // mu_s
  double rolling_friction = 5e-5;  // mu_r [m]
  double damping = 1e-5;         // gamma_n [s]
};

// The most particles a scene may have. Both backends index a particle's neighbour slots
// and wall histories as slot * N + i in 32-bit ints (44 slots on the device, so N below
// 4.8e7), and 1e7 particles already take 8.8 GB of device memory (bench/RESULTS.md); a
// scene file asking for more is refused before anything is allocated.
inline constexpr std::int64_t kMaxParticleCount = 40'000'000;

// The most Lacey sample cells over a drum (mixing.cell_size): two counts per cell are held
// at each sample, so 1e8 cells take 800 MB of host memory. Cells must also be at least a
// grain across (engine/scene_file.cpp); a drum of tens of millions of grains may need
// larger cells than that to stay below this count.
inline constexpr double kMaxSampleCells = 1e8;

struct ParticleSpec {
  double diameter = 0.003;       // mean d [m]
  double diameter_spread = 0.0;  // uniform in d*(1 -+ spread); 0 = monodisperse
  double density = 2500.0;       // rho [kg/m^3]
  double fill = 0.40;            // f, bed volume / drum volume (resolved either way)
  // SPEC §3 quotes phi_pack = 0.6313 as the value that gives the base case 14,030
  // particles; 0.6313 itself gives 14,028.9 -> 14,029. 0.63135 (which rounds to 0.6313)
  // gives 14,030.0, so it is the default.
  double packing_fraction = 0.63135;
  std::int64_t count = 14030;    // N, resolved from fill unless given
};

enum class SpeciesSplit { Axial, Radial };

struct TimeSpec {
  double dt = 1e-6;              // [s]
  bool allow_unstable_dt = false;  // permit dt > min(dt_R, dt_H) (stability studies)
  double t_max = 30.0;           // mixing clock limit [s]
};

struct SettlingSpec {
  double min_time = 0.1;   // [s] always settle at least this long
  double max_time = 1.0;   // [s] give up waiting for rest after this long
  double velocity = 0.005; // rest when kinetic energy per particle < 0.5 m v^2 [m/s]
};

struct MixingSpec {
  SpeciesSplit split = SpeciesSplit::Axial;
  double cell_size = 0.015;       // Lacey cube edge c [m] (default 5 d)
  int n_min = 10;                 // cells with fewer particles are not counted
  int axial_slices = 10;          // N_z for the axial-slice Lacey index
  double sample_interval = 0.05;  // delta_t_sample [s], a whole number of steps
  double target = 0.9;            // M for the mixing time
  double stop_level = 0.95;       // stop when M stayed >= this for one revolution
};

struct NeighbourSpec {
  double skin = 0.0006;  // Verlet skin [m] (default 0.2 d)
  int rebuild_every = 0; // 0: rebuild on displacement > skin/2; k > 0: every k steps too
  // Sort the particles by cell every k rebuilds (0 = never), so that neighbours sit close
  // in memory; no result changes (rows are summed in partner-id order). CPU: at the first
  // rebuild and every k-th after. CUDA: before the first step of a state, then at the
  // first chunk of steps after the host's checks (diagnostics.check_interval) have seen
  // k more rebuilds.
  int reorder_every = 50;
};

struct DiagnosticsSpec {
  int check_interval = 100;        // steps between instability checks
  double max_overlap_ratio = 0.05; // instability when max overlap / d exceeds this
  // Instability when a grain's leap-frog stability number (engine/physics/stability.hpp,
  // dt (dt + 2 gamma_n) (sum_walls k_c + 2 sum_pairs k_c) / 4m over its contacts) reaches
  // this; 1 is the bound of the linearised contacts, a larger value only loosens the check.
  double max_stability_number = 1.0;
};

// The precision of the contact arithmetic (kinematics of a contact and its force law).
// Positions, velocities, time and the contact history are double either way (DESIGN.md).
enum class ForcePrecision { Double, Float };

struct NumericsSpec {
  ForcePrecision force_precision = ForcePrecision::Double;
};

struct OutputSpec {
  double snapshot_interval = 0.0;  // [s] particle snapshots; 0 = none
};

struct Scene {
  std::string name = "scene";
  DrumSpec drum;
  BaffleSpec baffles;
  ParticleSpec particles;
  ContactSpec particle_particle;
  ContactSpec particle_wall;
  double gravity[3] = {0.0, -9.81, 0.0};  // lab frame [m/s^2]
  TimeSpec time;
  SettlingSpec settling;
  MixingSpec mixing;
  NeighbourSpec neighbours;
  DiagnosticsSpec diagnostics;
  OutputSpec output;
  NumericsSpec numerics;
  std::uint64_t seed = 1;
  // The study fidelity level this scene was resolved at ("" = none): a label, like name.
  // The settings it implies are already in the fields above (study/fidelity_levels.hpp).
  std::string fidelity;
};

// The two time-step criteria of SPEC §4, for the smallest particle of the scene; dt_H is
// that of the stiffer contact type (particle-particle or particle-wall).
struct TimeStepCriteria {
  double rayleigh = 0.0;  // dt_R [s]
  double hertz = 0.0;     // dt_H [s]
  double limit() const { return rayleigh < hertz ? rayleigh : hertz; }
};

TimeStepCriteria time_step_criteria(const Scene& scene);

// N = f * pi R^2 L * phi_pack / (pi d^3 / 6), rounded to the nearest integer (SPEC §3).
std::int64_t particle_count_from_fill(double fill, double radius, double length,
                                      double packing_fraction, double diameter);

// Plates for an arrangement (SPEC §2); Custom keeps the given list.
std::vector<Plate> resolve_plates(const BaffleSpec& baffles, const DrumSpec& drum);

// The same baffles turned by `angle` [rad] about the drum's axis, the drum's sense of
// rotation positive: the phase of a generated arrangement, or each custom plate's phi.
// A bed taken from a simulation whose drum has turned by `angle` (Simulation::drum_angle)
// continues in a new simulation of the turned scene, whose drum starts at angle 0, with
// every plate where it was (tumbler bench --flow-time). The angle is reduced to
// (-pi, pi] first, so that the phase stays as precise as the scene's own.
BaffleSpec baffles_turned_by(const BaffleSpec& baffles, double angle);

const char* to_string(Arrangement a);
const char* to_string(SpeciesSplit s);
const char* to_string(ForcePrecision p);

}  // namespace engine
