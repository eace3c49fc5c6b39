#include "engine/scene_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/packing.hpp"
#include "engine/physics/walls.hpp"

namespace engine {

namespace {

using nlohmann::json;

constexpr double kPi = 3.141592653589793238462643383279502884;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDensestPacking = 0.74048;  // pi / sqrt(18), Kepler

std::string pointer_token(const std::string& key) {  // RFC 6901 escaping
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

// Numbers in messages: shortest round-trip form, without a trailing ".0".
std::string fmt(double v) {
  std::string s = json(v).dump();
  if (s.size() > 2 && s.compare(s.size() - 2, 2, ".0") == 0) s.resize(s.size() - 2);
  return s;
}

std::string fmt3(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// What the user wrote, for "expected X, found Y".
std::string describe(const json& v) {
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  switch (v.type()) {
    case json::value_t::string:
      return "string " + text;
    case json::value_t::array:
      return "array " + text;
    case json::value_t::object:
      return "object " + text;
    case json::value_t::boolean:
      return "boolean " + text;
    case json::value_t::null:
      return "null";
    default:
      return text;
  }
}

struct Range {
  double lo, hi;
  bool lo_open, hi_open;
  bool contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string text() const {
    if (hi == kInf) return (lo_open ? "> " : ">= ") + fmt(lo);
    if (lo == -kInf) return (hi_open ? "< " : "<= ") + fmt(hi);
    return std::string("in ") + (lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) +
           (hi_open ? ")" : "]");
  }
};
constexpr Range kAny{-kInf, kInf, true, true};
constexpr Range kPositive{0.0, kInf, true, true};
constexpr Range kNonNegative{0.0, kInf, false, true};
constexpr Range kOpenUnit{0.0, 1.0, true, true};

// One JSON object being read: knows its pointer and its allowed keys, so every error
// can name the exact field. An absent block (j == nullptr) returns every fallback.
class Block {
 public:
  Block(const json* j, std::string pointer, const std::string& file,
        std::vector<std::string> allowed)
      : j_(j), pointer_(std::move(pointer)), file_(file) {
    if (!j_) return;
    if (!j_->is_object())
      throw InputError(file_, pointer_, "expected an object, found " + describe(*j_));
    for (const auto& item : j_->items()) {
      bool known = false;
      for (const auto& a : allowed) known = known || a == item.key();
      if (known) continue;
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw InputError(file_, pointer_ + "/" + pointer_token(item.key()),
                       "unknown key \"" + item.key() + "\"; allowed keys: " + list);
    }
  }

  const std::string& file() const { return file_; }
  std::string at(const std::string& key) const { return pointer_ + "/" + key; }
  const json* raw(const char* key) const {
    if (!j_) return nullptr;
    auto it = j_->find(key);
    return it == j_->end() ? nullptr : &*it;
  }
  bool has(const char* key) const { return raw(key) != nullptr; }
  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    throw InputError(file_, at(key), message);
  }

  Block child(const char* key, std::vector<std::string> allowed) const {
    return Block(raw(key), at(key), file_, std::move(allowed));
  }

  double number(const char* key, double fallback, Range r) const {
    const json* v = raw(key);
    if (!v) return fallback;
    return checked_number(*v, key, r);
  }

  double checked_number(const json& v, const std::string& key, Range r) const {
    const std::string want = r.hi == kInf && r.lo == -kInf ? "a number" : "a number " + r.text();
    if (!v.is_number()) fail(key, "expected " + want + ", found " + describe(v));
    double x = v.get<double>();
    if (x == 0.0) x = 0.0;  // -0.0 would dump differently from an equal 0.0
    if (!std::isfinite(x) || !r.contains(x)) fail(key, "expected " + want + ", found " + fmt(x));
    return x;
  }

  std::int64_t integer(const char* key, std::int64_t fallback, std::int64_t lo,
                       std::int64_t hi = std::numeric_limits<int>::max()) const {
    const json* v = raw(key);
    if (!v) return fallback;
    const std::string want =
        "an integer " +
        (hi == std::numeric_limits<int>::max() || hi == std::numeric_limits<std::int64_t>::max()
             ? ">= " + std::to_string(lo)
             : "in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    if (!v->is_number_integer()) fail(key, "expected " + want + ", found " + describe(*v));
    // Above the limit, the limit is said even where it is only the int range (a value of
    // 4294967298 was told "expected an integer >= 1": a review, session 36).
    const std::string range = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    if (v->is_number_unsigned()) {
      const auto u = v->get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(hi)) fail(key, "expected " + range + ", found " + v->dump());
      if (static_cast<std::int64_t>(u) < lo) fail(key, "expected " + want + ", found " + v->dump());
      return static_cast<std::int64_t>(u);
    }
    const auto i = v->get<std::int64_t>();
    if (i > hi) fail(key, "expected " + range + ", found " + v->dump());
    if (i < lo) fail(key, "expected " + want + ", found " + v->dump());
    return i;
  }

  std::uint64_t unsigned_integer(const char* key, std::uint64_t fallback) const {
    const json* v = raw(key);
    if (!v) return fallback;
    // JSON's -0 is a signed integer 0 to the parser: it is 0 (was "expected a non-negative
    // integer, found 0": a review, session 36).
    if (v->is_number_integer() && !v->is_number_unsigned() && v->get<std::int64_t>() == 0) return 0;
    if (!v->is_number_unsigned())
      fail(key, "expected a non-negative integer, found " + describe(*v));
    return v->get<std::uint64_t>();
  }

  bool boolean(const char* key, bool fallback) const {
    const json* v = raw(key);
    if (!v) return fallback;
    if (!v->is_boolean()) fail(key, "expected true or false, found " + describe(*v));
    return v->get<bool>();
  }

  std::string string(const char* key, const std::string& fallback) const {
    const json* v = raw(key);
    if (!v) return fallback;
    if (!v->is_string()) fail(key, "expected a string, found " + describe(*v));
    return v->get<std::string>();
  }

  // Index of the chosen option.
  std::size_t choice(const char* key, std::size_t fallback,
                     const std::vector<std::string>& options) const {
    const json* v = raw(key);
    if (!v) return fallback;
    std::string list;
    for (const auto& o : options) list += (list.empty() ? "\"" : ", \"") + o + "\"";
    if (v->is_string())
      for (std::size_t i = 0; i < options.size(); ++i)
        if (v->get<std::string>() == options[i]) return i;
    fail(key, "expected one of " + list + ", found " + describe(*v));
  }

  // A value given either in metres (key) or in multiples of the diameter (key_d).
  double length_or_multiple(const char* key, const char* key_d, double d, double default_multiple,
                            Range r) const {
    if (has(key) && has(key_d))
      fail(key_d, std::string("give either \"") + key + "\" or \"" + key_d + "\", not both");
    if (has(key)) return number(key, 0.0, r);
    return number(key_d, default_multiple, r) * d;
  }

 private:
  const json* j_;
  std::string pointer_;
  const std::string& file_;
};

void read_drum(const Block& b, DrumSpec& drum) {
  drum.radius = b.number("radius", drum.radius, kPositive);
  drum.length = b.number("length", drum.length, kPositive);
  if (b.has("rpm") && b.has("omega")) b.fail("omega", "give either \"rpm\" or \"omega\", not both");
  // pi / 30 keeps 30 rpm exactly equal to omega = pi (the base case either way).
  if (b.has("rpm")) drum.omega = b.number("rpm", 0.0, kAny) * (kPi / 30.0);
  drum.omega = b.number("omega", drum.omega, kAny);
}

void read_particles(const Block& root, Scene& s) {
  const Block b =
      root.child("particles", {"diameter", "diameter_spread", "density", "youngs_modulus",
                               "poisson_ratio", "fill", "count", "packing_fraction"});
  ParticleSpec& p = s.particles;
  p.diameter = b.number("diameter", p.diameter, kPositive);
  if (p.diameter >= s.drum.radius || p.diameter >= s.drum.length)
    b.fail("diameter", "expected a diameter below the drum radius " + fmt(s.drum.radius) +
                           " and length " + fmt(s.drum.length) + ", found " + fmt(p.diameter));
  p.diameter_spread = b.number("diameter_spread", p.diameter_spread, {0.0, 1.0, false, true});
  p.density = b.number("density", p.density, kPositive);
  p.packing_fraction =
      b.number("packing_fraction", p.packing_fraction, {0.0, kDensestPacking, true, false});
  const double youngs = b.number("youngs_modulus", s.particle_particle.youngs_modulus, kPositive);
  const double poisson =
      b.number("poisson_ratio", s.particle_particle.poisson_ratio, {-1.0, 0.5, true, true});
  s.particle_particle.youngs_modulus = youngs;
  s.particle_particle.poisson_ratio = poisson;

  const double r = s.drum.radius, l = s.drum.length, d = p.diameter;
  if (b.has("count")) {
    p.count = b.integer("count", 0, 1, kMaxParticleCount);
    if (b.has("fill")) {
      p.fill = b.number("fill", 0.0, kOpenUnit);
      const auto n = particle_count_from_fill(p.fill, r, l, p.packing_fraction, d);
      if (n != p.count)
        b.fail("count", "fill " + fmt(p.fill) + " gives " + std::to_string(n) +
                            " particles, but count is " + std::to_string(p.count) +
                            "; give either \"fill\" or \"count\"");
    } else {
      // Inverse of particle_count_from_fill, without the pi that cancels.
      p.fill = static_cast<double>(p.count) * d * d * d / (6.0 * r * r * l * p.packing_fraction);
      if (!(p.fill < 1.0))
        b.fail("count", std::to_string(p.count) + " particles are a fill of " + fmt3(p.fill) +
                            " at packing fraction " + fmt(p.packing_fraction) +
                            "; expected a fill in (0, 1): too many particles for the drum");
    }
  } else {
    p.fill = b.number("fill", p.fill, kOpenUnit);
    p.count = particle_count_from_fill(p.fill, r, l, p.packing_fraction, d);
    if (p.count < 1) b.fail("fill", "fill " + fmt(p.fill) + " gives no particles");
  }
  if (p.count > kMaxParticleCount)
    b.fail(b.has("count") ? "count" : "fill",
           "this drum and fill give " + std::to_string(p.count) + " particles; at most " +
               std::to_string(kMaxParticleCount) + " can be simulated (engine/scene.hpp)");

  // Walls default to the particles' material.
  const Block w = root.child("walls", {"youngs_modulus", "poisson_ratio"});
  s.particle_wall.youngs_modulus = w.number("youngs_modulus", youngs, kPositive);
  s.particle_wall.poisson_ratio = w.number("poisson_ratio", poisson, {-1.0, 0.5, true, true});
}

Plate read_plate(const Block& b, const DrumSpec& drum) {
  Plate p;
  for (const char* key : {"phi", "r_inner", "r_outer", "z_begin", "z_end"})
    if (!b.has(key)) b.fail(key, "missing required plate key \"" + std::string(key) + "\"");
  const double r = drum.radius, l = drum.length;
  // The ranges are spelled out because they depend on the plate's other edge.
  auto span = [&](const char* key, double lo, bool lo_open, double hi, const std::string& what) {
    const double v = b.number(key, 0.0, kAny);
    if (!Range{lo, hi, lo_open, !lo_open}.contains(
            v))  // [0, R) for r_inner, (r_inner, R] for r_outer
      b.fail(key,
             "expected " + what + ", found " + fmt(v) + ": the plate must lie inside the drum");
    return v;
  };
  p.phi = b.number("phi", 0.0, kAny);
  p.r_inner = span("r_inner", 0.0, false, r, "r_inner in [0, R = " + fmt(r) + ")");
  p.r_outer = span("r_outer", p.r_inner, true, r,
                   "r_outer in (r_inner = " + fmt(p.r_inner) + ", R = " + fmt(r) + "]");
  p.z_begin = span("z_begin", 0.0, false, l, "z_begin in [0, L = " + fmt(l) + ")");
  p.z_end = span("z_end", p.z_begin, true, l,
                 "z_end in (z_begin = " + fmt(p.z_begin) + ", L = " + fmt(l) + "]");
  return p;
}

bool same_plate(const Plate& a, const Plate& b, double scale) {
  // The derived list in a canonical file is bit-identical; the tolerance only forgives
  // hand-written decimals.
  const double tol = 1e-12 * scale;
  return std::fabs(a.phi - b.phi) <= 1e-12 && std::fabs(a.r_inner - b.r_inner) <= tol &&
         std::fabs(a.r_outer - b.r_outer) <= tol && std::fabs(a.z_begin - b.z_begin) <= tol &&
         std::fabs(a.z_end - b.z_end) <= tol;
}

void read_baffles(const Block& root, Scene& s) {
  const Block b = root.child("baffles", {"arrangement", "count", "length_ratio", "width_ratio",
                                         "thickness", "phase", "plates"});
  BaffleSpec& bs = s.baffles;
  static const std::vector<std::string> names = {"none", "alternate", "traditional", "custom"};
  const Arrangement kinds[] = {Arrangement::None, Arrangement::Alternate, Arrangement::Traditional,
                               Arrangement::Custom};
  bs.arrangement = kinds[b.choice("arrangement", 1, names)];
  bs.width_ratio = b.number("width_ratio", bs.width_ratio, kOpenUnit);
  bs.length_ratio = b.number("length_ratio", bs.length_ratio, {0.0, 1.0, true, false});
  bs.thickness = b.number("thickness", bs.thickness, {0.0, s.drum.radius, false, true});
  bs.phase = b.number("phase", bs.phase, kAny);
  const bool derived =
      bs.arrangement == Arrangement::Alternate || bs.arrangement == Arrangement::Traditional;
  bs.count = static_cast<int>(b.integer("count", bs.count, derived ? 1 : 0));
  // Checked before the plates are made: a count of 1e9 would allocate them all first.
  if (derived && bs.count > kMaxPlates)
    b.fail("count", "at most " + std::to_string(kMaxPlates) +
                        " baffle plates can be simulated, found a count of " + std::to_string(bs.count));
  if (bs.arrangement == Arrangement::Traditional) {
    if (b.has("length_ratio") && bs.length_ratio != 1.0)
      b.fail("length_ratio",
             "traditional baffles run the full drum length: expected 1 or no "
             "length_ratio, found " +
                 fmt(bs.length_ratio));
    bs.length_ratio = 1.0;
  }

  std::vector<Plate> given;
  if (const json* plates = b.raw("plates")) {
    if (!plates->is_array())
      b.fail("plates", "expected an array of plates, found " + describe(*plates));
    for (std::size_t i = 0; i < plates->size(); ++i)
      given.push_back(read_plate(Block(&(*plates)[i], b.at("plates/" + std::to_string(i)), b.file(),
                                       {"phi", "r_inner", "r_outer", "z_begin", "z_end"}),
                                 s.drum));
  }
  if (bs.arrangement == Arrangement::Custom) {
    if (!b.has("plates")) b.fail("plates", "arrangement \"custom\" requires a \"plates\" list");
    // An empty list is the unbaffled drum, which has one canonical form ("none") and so one
    // cache key; accepted, the same simulation would be run and cached under two.
    if (given.empty())
      b.fail("plates", "expected at least one plate in a \"custom\" list, found none; an "
                       "unbaffled drum is arrangement \"none\"");
    if (b.has("count") && static_cast<std::size_t>(bs.count) != given.size())
      b.fail("count", "custom count must equal the number of plates (" +
                          std::to_string(given.size()) + "), found " + std::to_string(bs.count));
    bs.count = static_cast<int>(given.size());
    // Two plates on the same half-plane (phi equal modulo 2 pi) whose rectangles overlap
    // are one wall given twice: a grain touching the overlap would feel it twice. Plates
    // that only meet along an edge, or lie on opposite half-planes (phi and phi + pi),
    // are separate walls.
    for (std::size_t j = 1; j < given.size(); ++j) {
      for (std::size_t i = 0; i < j; ++i) {
        const Plate& p = given[i];
        const Plate& q = given[j];
        const bool same_half_plane = std::fabs(std::remainder(p.phi - q.phi, 2.0 * kPi)) <= 1e-12;
        const bool overlap = std::min(p.r_outer, q.r_outer) > std::max(p.r_inner, q.r_inner) &&
                             std::min(p.z_end, q.z_end) > std::max(p.z_begin, q.z_begin);
        if (same_half_plane && overlap) {
          b.fail("plates/" + std::to_string(j),
                 "expected plates that do not overlap, but this one overlaps plate " + std::to_string(i) +
                     " on the same half-plane (phi " + fmt(q.phi) + " and " + fmt(p.phi) +
                     "): a grain would feel the overlap twice; join them into one plate");
        }
      }
    }
    bs.plates = given;  // resolve_plates keeps a custom list as it is
  }
  // Fields an arrangement does not use are set to their defaults, so that scenes that are
  // the same simulation have one canonical form and one cache key: "none" has no plates,
  // a "custom" list gives its own lengths and widths. Kept as written, a study varying
  // N_b and W_b/R on "none" ran four identical simulations under four keys (a review,
  // session 34). Scenes written with the defaults (every cached "none" point) keep their
  // form. The phase of a custom list stays: turning a scene (baffles_turned_by) moves it.
  const BaffleSpec unused{};
  if (bs.arrangement == Arrangement::None) {
    bs.count = unused.count;
    bs.thickness = unused.thickness;
    bs.phase = unused.phase;
  }
  if (bs.arrangement == Arrangement::None || bs.arrangement == Arrangement::Custom) {
    bs.length_ratio = unused.length_ratio;
    bs.width_ratio = unused.width_ratio;
  }
  bs.plates = resolve_plates(bs, s.drum);
  // The walls are a fixed-size table shared by both backends (engine/physics/walls.hpp:
  // one bit per wall in a 64-bit contact mask), so more plates cannot be simulated.
  if (bs.plates.size() > static_cast<std::size_t>(kMaxPlates))
    b.fail(bs.arrangement == Arrangement::Custom ? "plates" : "count",
           "at most " + std::to_string(kMaxPlates) + " baffle plates can be simulated, this gives " +
               std::to_string(bs.plates.size()));
  if (bs.arrangement != Arrangement::Custom && b.has("plates")) {
    bool same = given.size() == bs.plates.size();
    for (std::size_t i = 0; same && i < given.size(); ++i)
      same = same_plate(given[i], bs.plates[i], std::max(s.drum.radius, s.drum.length));
    if (!same)
      b.fail("plates", std::string("plates are derived for arrangement \"") +
                           to_string(bs.arrangement) +
                           "\" and the given list differs; remove "
                           "\"plates\" or use arrangement \"custom\"");
  }
}

void read_contact(const Block& root, Scene& s) {
  const Block b = root.child("contact", {"damping", "particle_particle", "particle_wall"});
  const double damping = b.number("damping", s.particle_particle.damping, kNonNegative);
  const std::pair<const char*, ContactSpec*> types[] = {{"particle_particle", &s.particle_particle},
                                                        {"particle_wall", &s.particle_wall}};
  for (const auto& [key, spec] : types) {
    const Block c = b.child(key, {"friction", "rolling_friction", "damping"});
    spec->friction = c.number("friction", spec->friction, kNonNegative);
    spec->rolling_friction = c.number("rolling_friction", spec->rolling_friction, kNonNegative);
    spec->damping = c.number("damping", damping, kNonNegative);
  }
}

void read_gravity(const Block& root, Scene& s) {
  const json* g = root.raw("gravity");
  if (!g) return;
  if (g->is_array()) {
    if (g->size() != 3)
      root.fail("gravity", "expected a magnitude or an array of 3 numbers [gx, gy, gz], found " +
                               describe(*g));
    for (int i = 0; i < 3; ++i)
      s.gravity[i] = root.checked_number((*g)[i], "gravity/" + std::to_string(i), kAny);
    return;
  }
  if (!g->is_number())
    root.fail("gravity",
              "expected a magnitude >= 0 (along -y) or [gx, gy, gz], found " + describe(*g));
  const double magnitude = root.number("gravity", 0.0, kNonNegative);
  s.gravity[0] = 0.0;
  s.gravity[1] = magnitude == 0.0 ? 0.0 : -magnitude;  // never -0.0
  s.gravity[2] = 0.0;
}

void require_whole_steps(const Block& b, const char* key, double interval, double dt) {
  const std::string problem = whole_steps_problem(interval, dt);
  if (!problem.empty()) b.fail(key, problem);
}

void read_time(const Block& root, Scene& s) {
  const Block b = root.child("time", {"dt", "allow_unstable_dt", "t_max"});
  s.time.dt = b.number("dt", s.time.dt, kPositive);
  s.time.allow_unstable_dt = b.boolean("allow_unstable_dt", s.time.allow_unstable_dt);
  s.time.t_max = b.number("t_max", s.time.t_max, kPositive);
  const TimeStepCriteria c = time_step_criteria(s);
  if (s.time.dt > c.limit() && !s.time.allow_unstable_dt)
    b.fail("dt", "dt = " + fmt(s.time.dt) + " s exceeds min(dt_Rayleigh = " + fmt3(c.rayleigh) +
                     " s, dt_Hertz = " + fmt3(c.hertz) + " s) = " + fmt3(c.limit()) +
                     " s; use a smaller dt or set \"allow_unstable_dt\": true");
}

void read_settling(const Block& root, Scene& s) {
  const Block b = root.child("settling", {"min_time", "max_time", "velocity"});
  s.settling.min_time = b.number("min_time", s.settling.min_time, kNonNegative);
  s.settling.max_time = b.number("max_time", s.settling.max_time, kNonNegative);
  s.settling.velocity = b.number("velocity", s.settling.velocity, kNonNegative);
  if (s.settling.min_time > s.settling.max_time)
    b.fail(b.has("max_time") ? "max_time" : "min_time",
           "expected min_time <= max_time, found min_time " + fmt(s.settling.min_time) +
               " > max_time " + fmt(s.settling.max_time));
}

void read_mixing(const Block& root, Scene& s) {
  const Block b = root.child("mixing", {"split", "cell_size", "cell_size_d", "n_min",
                                        "axial_slices", "sample_interval", "target", "stop_level"});
  MixingSpec& m = s.mixing;
  m.split =
      b.choice("split", 0, {"axial", "radial"}) == 0 ? SpeciesSplit::Axial : SpeciesSplit::Radial;
  m.cell_size =
      b.length_or_multiple("cell_size", "cell_size_d", s.particles.diameter, 5.0, kPositive);
  // Sample cells finer than a grain measure nothing (SPEC §6 counts cells of several grains,
  // 5 d by default), and their grid (objectives/lacey.cpp: (2 ceil(R/c))^2 2 ceil(L/2c)
  // cells) outgrew memory: 1e-5 m ran out of it, 1e-300 overflowed the count to a 2x2x2
  // grid and measured another M without a word (a review, session 36).
  const std::string cell_field = b.has("cell_size_d") ? "cell_size_d" : "cell_size";
  if (m.cell_size < s.particles.diameter * (1.0 - 1e-12))
    b.fail(cell_field, "expected a sample cell of at least one grain diameter d = " + fmt(s.particles.diameter) +
                           " m (cell_size_d >= 1; the default is 5 d), found " + fmt(m.cell_size) + " m");
  const double cells = std::pow(2.0 * std::ceil(s.drum.radius / m.cell_size), 2) *
                       (2.0 * std::ceil(0.5 * s.drum.length / m.cell_size));
  if (cells > kMaxSampleCells)
    b.fail(cell_field, "expected at most " + fmt(kMaxSampleCells) + " sample cells over the drum, found " +
                           fmt(cells) + " for cell size " + fmt(m.cell_size) + " m: choose larger cells");
  m.n_min = static_cast<int>(b.integer("n_min", m.n_min, 1));
  m.axial_slices = static_cast<int>(b.integer("axial_slices", m.axial_slices, 1));
  // More slices than grains leave most slices empty (a count near INT_MAX took gigabytes).
  // The default 10 stays allowed for scenes of fewer grains (a validation case has one or
  // two; a scene written out has it explicitly), and slices thinner than a grain are too:
  // the default is that in a test drum of 6 d.
  const std::int64_t most_slices = std::max<std::int64_t>(s.particles.count, MixingSpec{}.axial_slices);
  if (m.axial_slices > most_slices)
    b.fail("axial_slices", "expected at most " + std::to_string(most_slices) +
                               " axial slices (as many as particles, or the default " +
                               std::to_string(MixingSpec{}.axial_slices) + "), found " + std::to_string(m.axial_slices));
  m.sample_interval = b.number("sample_interval", m.sample_interval, kPositive);
  require_whole_steps(b, "sample_interval", m.sample_interval, s.time.dt);
  m.target = b.number("target", m.target, kOpenUnit);
  m.stop_level = b.number("stop_level", m.stop_level, kOpenUnit);
  // A run stops once M has stayed at stop_level for a revolution: above it, the target
  // may be cut off before M gets there, and a design that mixes is censored.
  if (m.target > m.stop_level)
    b.fail(b.has("target") ? "target" : "stop_level",
           "expected target <= stop_level (a run stops once M has stayed at stop_level for a "
           "revolution, which may come before M reaches a higher target), found target " +
               fmt(m.target) + " > stop_level " + fmt(m.stop_level));
  // At least one sample after the start of mixing (M at t = 0 is not one): a sample
  // interval past t_max ran on past t_max to its first sample (a review: 100 x t_max).
  if (m.sample_interval > s.time.t_max * (1.0 + 1e-12)) {
    const std::string message = "expected sample_interval <= time.t_max (at least one sample of M before "
                                "the run ends), found sample_interval " + fmt(m.sample_interval) +
                                " s > t_max " + fmt(s.time.t_max) + " s";
    if (b.has("sample_interval")) b.fail("sample_interval", message);
    throw InputError(b.file(), "/time/t_max", message);
  }
}

void read_rest(const Block& root, Scene& s) {
  const Block n = root.child("neighbours", {"skin", "skin_d", "rebuild_every", "reorder_every"});
  s.neighbours.skin =
      n.length_or_multiple("skin", "skin_d", s.particles.diameter, 0.2, kNonNegative);
  s.neighbours.rebuild_every =
      static_cast<int>(n.integer("rebuild_every", s.neighbours.rebuild_every, 0));
  s.neighbours.reorder_every =
      static_cast<int>(n.integer("reorder_every", s.neighbours.reorder_every, 0));

  const Block d =
      root.child("diagnostics", {"check_interval", "max_overlap_ratio", "max_stability_number"});
  s.diagnostics.check_interval =
      static_cast<int>(d.integer("check_interval", s.diagnostics.check_interval, 1));
  s.diagnostics.max_overlap_ratio =
      d.number("max_overlap_ratio", s.diagnostics.max_overlap_ratio, kPositive);
  s.diagnostics.max_stability_number =
      d.number("max_stability_number", s.diagnostics.max_stability_number, kPositive);

  const Block num = root.child("numerics", {"force_precision"});
  s.numerics.force_precision = num.choice("force_precision", 0, {"double", "float"}) == 0
                                   ? ForcePrecision::Double
                                   : ForcePrecision::Float;

  const Block o = root.child("output", {"snapshot_interval"});
  s.output.snapshot_interval =
      o.number("snapshot_interval", s.output.snapshot_interval, kNonNegative);
  if (s.output.snapshot_interval > 0.0)
    require_whole_steps(o, "snapshot_interval", s.output.snapshot_interval, s.time.dt);
}

}  // namespace

std::string whole_steps_problem(double interval, double dt) {
  const double steps = interval / dt;
  if (std::fabs(steps - std::round(steps)) > 1e-6 * steps || std::round(steps) < 1.0)
    return "expected a whole number of time steps (dt = " + fmt(dt) + " s), found " + fmt(interval) +
           " s = " + fmt(steps) + " steps";
  return "";
}

Scene scene_from_json(const json& j, const std::string& source_name) {
  // A study file where a scene is expected (bench --base-case, validate --repose, a
  // study's base_scene): said as such, rather than as its first key unknown to a scene.
  if (j.is_object() && (j.contains("base_scene") || j.contains("driver"))) {
    throw InputError(source_name, "",
                     "expected a scene file, found a study file (it has \"" +
                         std::string(j.contains("base_scene") ? "base_scene" : "driver") +
                         "\"): give a scene here, such as the study's base scene");
  }
  Scene s;
  const Block root(
      &j, "", source_name,
      {"name", "seed", "drum", "baffles", "particles", "walls", "contact", "gravity", "time",
       "settling", "mixing", "neighbours", "diagnostics", "output", "numerics", "fidelity",
       "derived"});
  s.name = root.string("name", s.name);
  // The name is the default output directory, results/<name> (tumbler run): one plain
  // path component, so that a scene cannot write outside results/ or into it directly.
  if (!usable_as_directory_name(s.name))
    root.fail("name", std::string(kDirectoryNameRule) + ", found " + json(s.name).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
  s.fidelity = root.string("fidelity", s.fidelity);
  s.seed = root.unsigned_integer("seed", s.seed);
  read_drum(root.child("drum", {"radius", "length", "rpm", "omega"}), s.drum);
  // Order matters: later blocks validate against the drum, d and dt read before them.
  read_particles(root, s);
  read_baffles(root, s);
  read_contact(root, s);
  read_gravity(root, s);
  read_time(root, s);
  read_settling(root, s);
  read_mixing(root, s);
  read_rest(root, s);
  // Informational (scene_to_json writes it so that a dump reads back): recomputed, never
  // read, so a dump whose fill was edited is not contradicted by its stale count.
  root.child("derived", {"particle_count", "dt_rayleigh", "dt_hertz", "dt_limit"});
  // Last: the lattice depends on the drum, the grains and the plates together.
  const std::string shortfall = lattice_shortfall(s);
  if (!shortfall.empty()) throw InputError(source_name, "/particles", shortfall);
  return s;
}

bool usable_as_directory_name(const std::string& name) {
  const bool control = std::any_of(name.begin(), name.end(), [](char c) {
    return static_cast<unsigned char>(c) < 0x20 || c == 0x7f;
  });
  return !name.empty() && name != "." && name != ".." && name.size() <= kMaxNameBytes && !control &&
         name.find_first_of("/\\") == std::string::npos;
}

Scene read_scene_file(const std::string& path) {
  return scene_from_json(read_json_file(path, "scene file"), path);
}

json scene_to_json(const Scene& s) {
  json j;
  j["name"] = s.name;
  j["seed"] = s.seed;
  j["drum"] = {{"radius", s.drum.radius}, {"length", s.drum.length}, {"omega", s.drum.omega}};
  const BaffleSpec& b = s.baffles;
  json plates = json::array();
  for (const Plate& p : b.plates)
    plates.push_back({{"phi", p.phi},
                      {"r_inner", p.r_inner},
                      {"r_outer", p.r_outer},
                      {"z_begin", p.z_begin},
                      {"z_end", p.z_end}});
  j["baffles"] = {{"arrangement", to_string(b.arrangement)},
                  {"count", b.count},
                  {"length_ratio", b.length_ratio},
                  {"width_ratio", b.width_ratio},
                  {"thickness", b.thickness},
                  {"phase", b.phase},
                  {"plates", plates}};
  const ParticleSpec& p = s.particles;
  j["particles"] = {{"diameter", p.diameter},
                    {"diameter_spread", p.diameter_spread},
                    {"density", p.density},
                    {"fill", p.fill},
                    {"count", p.count},
                    {"packing_fraction", p.packing_fraction},
                    {"youngs_modulus", s.particle_particle.youngs_modulus},
                    {"poisson_ratio", s.particle_particle.poisson_ratio}};
  j["walls"] = {{"youngs_modulus", s.particle_wall.youngs_modulus},
                {"poisson_ratio", s.particle_wall.poisson_ratio}};
  auto contact = [](const ContactSpec& c) {
    return json{
        {"friction", c.friction}, {"rolling_friction", c.rolling_friction}, {"damping", c.damping}};
  };
  j["contact"] = {{"particle_particle", contact(s.particle_particle)},
                  {"particle_wall", contact(s.particle_wall)}};
  j["gravity"] = {s.gravity[0], s.gravity[1], s.gravity[2]};
  j["time"] = {
      {"dt", s.time.dt}, {"allow_unstable_dt", s.time.allow_unstable_dt}, {"t_max", s.time.t_max}};
  j["settling"] = {{"min_time", s.settling.min_time},
                   {"max_time", s.settling.max_time},
                   {"velocity", s.settling.velocity}};
  const MixingSpec& m = s.mixing;
  j["mixing"] = {{"split", to_string(m.split)},
                 {"cell_size", m.cell_size},
                 {"n_min", m.n_min},
                 {"axial_slices", m.axial_slices},
                 {"sample_interval", m.sample_interval},
                 {"target", m.target},
                 {"stop_level", m.stop_level}};
  j["neighbours"] = {{"skin", s.neighbours.skin},
                     {"rebuild_every", s.neighbours.rebuild_every},
                     {"reorder_every", s.neighbours.reorder_every}};
  j["diagnostics"] = {{"check_interval", s.diagnostics.check_interval},
                      {"max_overlap_ratio", s.diagnostics.max_overlap_ratio},
                      {"max_stability_number", s.diagnostics.max_stability_number}};
  j["numerics"] = {{"force_precision", to_string(s.numerics.force_precision)}};
  // A label like the name (the cache key leaves both out); written only when set.
  if (!s.fidelity.empty()) j["fidelity"] = s.fidelity;
  j["output"] = {{"snapshot_interval", s.output.snapshot_interval}};
  const TimeStepCriteria c = time_step_criteria(s);
  j["derived"] = {{"particle_count", p.count},
                  {"dt_rayleigh", c.rayleigh},
                  {"dt_hertz", c.hertz},
                  {"dt_limit", c.limit()}};
  return j;
}

}  // namespace engine
