#include "study/checkpoint.hpp"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "engine/version.hpp"
#include "study/hdf5_file.hpp"
#include "study/point_cache.hpp"
#include "study/result_record.hpp"

namespace study {

namespace {

constexpr const char* kKind = "tumbler-checkpoint";

std::vector<double> flat(const std::vector<engine::Vec3>& v) {
  std::vector<double> out;
  out.reserve(3 * v.size());
  for (const engine::Vec3& x : v) out.insert(out.end(), {x.x, x.y, x.z});
  return out;
}

std::vector<engine::Vec3> vecs(const std::vector<double>& f) {
  std::vector<engine::Vec3> out(f.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = {f[3 * i], f[3 * i + 1], f[3 * i + 2]};
  return out;
}

void write_body(h5::Group g, const RunCheckpoint& c) {
  const engine::EngineState& e = c.engine;
  g.write_string_attribute("kind", kKind);
  g.write_int64_attribute("step", e.step);
  g.write_int64_attribute("rebuilds", e.rebuilds);
  g.write_int64_attribute("contacts_known", e.contacts.empty() ? 0 : 1);
  g.write_int64_attribute("mixing_start_step", c.mixing_start_step);
  g.write_int64_attribute("mixing_steps", c.mixing_steps);
  g.write_double_attribute("time", e.time);
  g.write_double_attribute("drum_angle", e.drum_angle);
  g.write_double_attribute("omega", e.omega);
  g.write_double_attribute("above_since", c.above_since);
  g.write_double_attribute("mixing_wall", c.mixing_wall);
  g.write_doubles_2d("position", flat(e.position), 3);
  g.write_doubles_2d("velocity", flat(e.velocity), 3);
  g.write_doubles_2d("angular_velocity", flat(e.angular_velocity), 3);
  g.write_doubles("radius", e.radius);
  g.write_uint8s("species", e.species);
  g.write_int64s("contacts", std::vector<std::int64_t>(e.contacts.begin(), e.contacts.end()));
  std::vector<std::uint32_t> pi, pj, wi;
  std::vector<std::int64_t> ww;
  std::vector<engine::Vec3> ph, wh;
  for (const auto& p : e.pairs) pi.push_back(p.i), pj.push_back(p.j), ph.push_back(p.h);
  for (const auto& w : e.walls) wi.push_back(w.i), ww.push_back(w.wall), wh.push_back(w.h);
  g.write_uint32s("pair_i", pi);
  g.write_uint32s("pair_j", pj);
  g.write_doubles_2d("pair_h", flat(ph), 3);
  g.write_uint32s("wall_i", wi);
  g.write_int64s("wall_w", ww);
  g.write_doubles_2d("wall_h", flat(wh), 3);
  g.write_uint32s("tracker_ids", c.tracker.ids);
  g.write_uint8s("tracker_species", c.tracker.species);
  g.write_uint8s("tracker_interior", c.tracker.interior);
  g.write_doubles("tracker_z0", c.tracker.z0);
  g.write_doubles("tracker_z_prev", c.tracker.z_prev);
}

// Throws on anything missing or inconsistent (the caller quarantines the file).
RunCheckpoint read_body(const h5::Group& g, RunResult partial) {
  if (g.read_string_attribute("kind") != kKind) throw std::runtime_error("not a tumbler checkpoint");
  RunCheckpoint c;
  engine::EngineState& e = c.engine;
  e.step = g.read_int64_attribute("step");
  e.rebuilds = g.read_int64_attribute("rebuilds");
  c.mixing_start_step = g.read_int64_attribute("mixing_start_step");
  c.mixing_steps = g.read_int64_attribute("mixing_steps");
  e.time = g.read_double_attribute("time");
  e.drum_angle = g.read_double_attribute("drum_angle");
  e.omega = g.read_double_attribute("omega");
  c.above_since = g.read_double_attribute("above_since");
  c.mixing_wall = g.read_double_attribute("mixing_wall");
  e.position = vecs(g.read_doubles_2d("position", 3));
  e.velocity = vecs(g.read_doubles_2d("velocity", 3));
  e.angular_velocity = vecs(g.read_doubles_2d("angular_velocity", 3));
  e.radius = g.read_doubles("radius");
  e.species = g.read_uint8s("species");
  const std::vector<std::int64_t> contacts = g.read_int64s("contacts");
  e.contacts.assign(contacts.begin(), contacts.end());
  if (g.read_int64_attribute("contacts_known") != (e.contacts.empty() ? 0 : 1)) {
    throw std::runtime_error("contacts_known disagrees with the contacts dataset");
  }
  const auto pi = g.read_uint32s("pair_i"), pj = g.read_uint32s("pair_j"), wi = g.read_uint32s("wall_i");
  const auto ww = g.read_int64s("wall_w");
  const auto ph = vecs(g.read_doubles_2d("pair_h", 3)), wh = vecs(g.read_doubles_2d("wall_h", 3));
  if (pj.size() != pi.size() || ph.size() != pi.size() || ww.size() != wi.size() || wh.size() != wi.size()) {
    throw std::runtime_error("history datasets of different lengths");
  }
  for (std::size_t k = 0; k < pi.size(); ++k) e.pairs.push_back({pi[k], pj[k], ph[k]});
  for (std::size_t k = 0; k < wi.size(); ++k) e.walls.push_back({wi[k], static_cast<int>(ww[k]), wh[k]});
  const std::size_t n = e.position.size();
  if (e.velocity.size() != n || e.angular_velocity.size() != n || e.radius.size() != n ||
      e.species.size() != n || (!e.contacts.empty() && e.contacts.size() != n) ||
      static_cast<std::int64_t>(n) != partial.particle_count) {
    throw std::runtime_error("particle arrays of different lengths");
  }
  c.tracker.ids = g.read_uint32s("tracker_ids");
  c.tracker.species = g.read_uint8s("tracker_species");
  c.tracker.interior = g.read_uint8s("tracker_interior");
  c.tracker.z0 = g.read_doubles("tracker_z0");
  c.tracker.z_prev = g.read_doubles("tracker_z_prev");
  if (!partial.axial.present) throw std::runtime_error("no axial series");
  c.tracker.series = partial.axial.series;
  if (partial.curve.time.empty()) throw std::runtime_error("no mixing curve");
  c.partial = std::move(partial);
  return c;
}

}  // namespace

void write_checkpoint(const std::string& path, const RunCheckpoint& c) {
  RunResult r = c.partial;
  r.axial.present = true;
  r.axial.series = c.tracker.series;
  auto held = h5::lock();
  h5::File f = h5::File::create_in_memory(path);
  write_result_into(f, r);
  write_body(f.create_group("checkpoint"), c);
  f.write_atomically(path);
}

std::optional<RunCheckpoint> read_checkpoint(const std::string& path, const std::string& scene_json,
                                             const std::string& quarantine_dir, std::string* note) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  // One this process may not read is not corrupt: unused, and left where it is.
  const std::string unreadable = h5::unreadable_reason(path);
  if (!unreadable.empty()) {
    if (note) *note = "checkpoint '" + path + "' not used (cannot be read: " + unreadable + "); left in place";
    return std::nullopt;
  }
  std::string why;
  try {
    auto held = h5::lock();
    if (!h5::is_hdf5(path)) throw std::runtime_error("not an HDF5 file");
    h5::File f = h5::File::open_sealed_read_only(path);
    RunResult partial = read_result_from(f, path);
    if (partial.scene_json != scene_json) throw std::runtime_error("a checkpoint of another scene");
    if (partial.provenance.physics_version != engine::kPhysicsVersion) {
      throw std::runtime_error("physics version " + std::to_string(partial.provenance.physics_version) +
                               ", this build has " + std::to_string(engine::kPhysicsVersion));
    }
    RunCheckpoint c = read_body(f.open_group("checkpoint"), std::move(partial));
    f.close();
    return c;
  } catch (const std::exception& e) {
    why = e.what();
  }
  // Gone meanwhile (another process finished the point and removed it): no checkpoint.
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  std::string where;
  try {
    where = "moved to " + quarantine_file(quarantine_dir, std::filesystem::path(path).stem().string(), path);
  } catch (const std::exception& e) {
    where = std::string("left in place: ") + e.what();
  }
  if (note) *note = "checkpoint '" + path + "' not used (" + why + "); " + where;
  return std::nullopt;
}

}  // namespace study
