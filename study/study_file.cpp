#include "study/study_file.hpp"

#include <algorithm>

#include <limits>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <utility>

#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/scene_file.hpp"
#include "study/fidelity_levels.hpp"

namespace study {

namespace {

using engine::InputError;
using nlohmann::json;
namespace fs = std::filesystem;

std::string token(const std::string& key) {  // RFC 6901 escaping
  std::string out;
  for (char c : key) out += c == '~' ? "~0" : c == '/' ? "~1" : std::string(1, c);
  return out;
}

// Numbers in messages: shortest round-trip form, without a trailing ".0".
std::string fmt(double v) {
  std::string s = json(v).dump();
  if (s.size() > 2 && s.compare(s.size() - 2, 2, ".0") == 0) s.resize(s.size() - 2);
  return s;
}

std::string describe(const json& v) {
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  if (v.is_string()) return "string " + text;
  if (v.is_array()) return "array " + text;
  if (v.is_object()) return "object " + text;
  if (v.is_boolean()) return "boolean " + text;
  return text;
}

std::string quoted_list(const std::vector<std::string>& options) {
  std::string list;
  for (const auto& o : options) list += (list.empty() ? "\"" : ", \"") + o + "\"";
  return list;
}

// One JSON object of the study file, checked against its allowed keys on construction.
class Obj {
 public:
  Obj(const json& j, std::string ptr, const std::string& file, std::vector<std::string> allowed)
      : j_(j), ptr_(std::move(ptr)), file_(file) {
    if (!j.is_object()) throw InputError(file_, ptr_, "expected an object, found " + describe(j));
    for (const auto& item : j.items()) {
      bool known = false;
      for (const auto& a : allowed) known = known || a == item.key();
      if (!known) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        throw InputError(file_, ptr_ + "/" + token(item.key()),
                         "unknown key \"" + item.key() + "\"; allowed keys: " + list);
      }
    }
  }
  // key is a relative pointer ("values/2"), so it is not escaped.
  std::string at(const std::string& key) const { return ptr_ + "/" + key; }
  const std::string& pointer() const { return ptr_; }
  const json* raw(const std::string& key) const {
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  bool has(const std::string& key) const { return raw(key) != nullptr; }
  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    throw InputError(file_, key.empty() ? ptr_ : at(key), message);
  }
  const json& required(const std::string& key) const {
    if (!has(key)) fail(key, "missing required key \"" + key + "\"");
    return *raw(key);
  }
  double number(const std::string& key, double fallback, double lo = -HUGE_VAL) const {
    const json* v = raw(key);
    if (!v) return fallback;
    const std::string want = lo == -HUGE_VAL ? "a number" : "a number >= " + fmt(lo);
    if (!v->is_number()) fail(key, "expected " + want + ", found " + describe(*v));
    const double x = v->get<double>();
    if (!std::isfinite(x) || x < lo) fail(key, "expected " + want + ", found " + fmt(x));
    return x;
  }
  int integer(const std::string& key, int fallback, int lo) const {
    const json* v = raw(key);
    if (!v) return fallback;
    // The upper limit keeps the value an int (and a study's counts sane); it is said too.
    const std::string want = "an integer from " + std::to_string(lo) + " to 1000000000";
    if (!v->is_number_integer()) fail(key, "expected " + want + ", found " + describe(*v));
    const bool huge = v->is_number_unsigned() && v->get<std::uint64_t>() > 1000000000u;
    if (huge || v->get<std::int64_t>() < lo)  // the limit keeps it an int
      fail(key, "expected " + want + ", found " + v->dump());
    return v->get<int>();
  }
  std::uint64_t seed(const std::string& key, std::uint64_t fallback) const {
    const json* v = raw(key);
    if (!v) return fallback;
    // JSON's -0 is a signed integer 0 to the parser: it is 0 (was "expected a non-negative
    // integer, found 0": a review, session 36).
    if (v->is_number_integer() && !v->is_number_unsigned() && v->get<std::int64_t>() == 0) return 0;
    if (!v->is_number_unsigned())
      fail(key, "expected a non-negative integer, found " + describe(*v));
    return v->get<std::uint64_t>();
  }
  std::string choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& options) const {
    const json* v = raw(key);
    if (!v) return fallback;
    if (v->is_string())
      for (const auto& o : options)
        if (o == v->get<std::string>()) return o;
    fail(key, "expected one of " + quoted_list(options) + ", found " + describe(*v));
  }
  std::string string(const std::string& key, const std::string& fallback) const {
    const json* v = raw(key);
    if (!v) return fallback;
    if (!v->is_string() || v->get<std::string>().empty())
      fail(key, "expected a non-empty string, found " + describe(*v));
    return v->get<std::string>();
  }
  // An array of finite numbers, one per continuous parameter.
  std::vector<double> numbers(const std::string& key, std::size_t count,
                              const std::string& what) const {
    const json* v = raw(key);
    if (!v) return {};
    if (!v->is_array() || v->size() != count)
      fail(key, "expected an array of " + std::to_string(count) + " numbers (one per " + what +
                    "), found " + describe(*v));
    std::vector<double> out;
    for (std::size_t i = 0; i < count; ++i) {
      const json& x = (*v)[i];
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        fail(key + "/" + std::to_string(i), "expected a number, found " + describe(x));
      out.push_back(x.get<double>());
    }
    return out;
  }

 private:
  const json& j_;
  std::string ptr_;
  const std::string& file_;
};

// Two user-form keys for one field: setting one must remove the other, or the scene
// reader would refuse the pair ("give either ... not both").
struct Alternative {
  const char* block;
  const char* key;
  const char* other;
};
constexpr Alternative kAlternatives[] = {
    {"drum", "rpm", "omega"},
    {"drum", "omega", "rpm"},
    {"particles", "fill", "count"},
    {"particles", "count", "fill"},
    {"mixing", "cell_size", "cell_size_d"},
    {"mixing", "cell_size_d", "cell_size"},
    {"neighbours", "skin", "skin_d"},
    {"neighbours", "skin_d", "skin"},
};

// The user-form aliases that scene_to_json writes under another key; the existence and
// type checks look at the canonical key.
std::string canonical_pointer(const std::string& ptr) {
  if (ptr == "/drum/rpm") return "/drum/omega";
  if (ptr == "/mixing/cell_size_d") return "/mixing/cell_size";
  if (ptr == "/neighbours/skin_d") return "/neighbours/skin";
  return ptr;
}

bool is_custom(const json& scene) {
  const auto b = scene.find("baffles");
  if (b == scene.end() || !b->is_object()) return false;
  const auto a = b->find("arrangement");
  return a != b->end() && *a == "custom";
}

// A canonical dump carries copies of derived values; dropping them keeps the base in the
// form a user edits, so varying, say, /particles/fill does not clash with a stale count.
void to_user_form(json& scene) {
  scene.erase("derived");
  if (!is_custom(scene) && scene.contains("baffles")) scene["baffles"].erase("plates");
  if (scene.contains("particles") && scene["particles"].contains("fill"))
    scene["particles"].erase("count");
}

// Sets one field of a user-form scene as a user editing the file would.
void set_field(json& scene, const std::string& ptr, const json& value) {
  const json::json_pointer p(ptr);
  const std::string block = p.parent_pointer().to_string();
  for (const Alternative& a : kAlternatives)
    if (block == std::string("/") + a.block && p.back() == a.key && scene.contains(a.block))
      scene[a.block].erase(a.other);
  // A gravity magnitude is the user-form shorthand of [0, -g, 0]; a component needs the
  // array form.
  if (ptr.rfind("/gravity/", 0) == 0 && !scene.contains("gravity")) {
    const engine::Scene defaults;
    scene["gravity"] = {defaults.gravity[0], defaults.gravity[1], defaults.gravity[2]};
  } else if (ptr.rfind("/gravity/", 0) == 0 && scene["gravity"].is_number()) {
    const double g = scene["gravity"].get<double>();
    scene["gravity"] = {0.0, g == 0.0 ? 0.0 : -g, 0.0};
  }
  scene[p] = value;  // creates the intermediate objects
}

json point_value(const Parameter& p, double v, const std::string& file) {
  if (!p.labels.empty()) {
    if (!(v >= 0.0) || v != std::round(v) || v >= static_cast<double>(p.labels.size()))
      throw InputError(file, p.pointer,
                       "expected the index of one of " + quoted_list(p.labels) + " for " +
                           p.name + ", found " + fmt(v));
    return p.labels[static_cast<std::size_t>(v)];
  }
  if (!p.integer) return v;
  if (!std::isfinite(v) || v != std::round(v) || std::fabs(v) > 9e15)
    throw InputError(file, p.pointer, "expected an integer for " + p.name + ", found " + fmt(v));
  return static_cast<std::int64_t>(v);
}

// Re-anchors an error of an inline scene at its place in the study file.
[[noreturn]] void rethrow_at(const InputError& e, const std::string& file, const std::string& at) {
  throw InputError(file, at + e.json_path(), e.message());
}

json read_base_scene(const Obj& root, const std::string& file) {
  const json& base = root.required("base_scene");
  json scene;
  // Where the scene's "fidelity" label, if any, was written: the base scene file, the
  // inline base scene, or the overrides.
  std::pair<std::string, std::string> label_at{file, "/base_scene/fidelity"};
  if (base.is_string()) {
    const std::string rel = base.get<std::string>();
    const std::string path = (fs::path(file).parent_path() / rel).lexically_normal().string();
    // "" (or a directory) would open the study's own folder and be reported there.
    std::error_code ec;
    if (rel.empty() || fs::is_directory(path, ec))
      root.fail("base_scene", "expected the path of a scene file (relative to the study file), found " +
                                  (rel.empty() ? std::string("an empty string") : "the directory \"" + path + "\""));
    if (!std::ifstream(path))
      root.fail("base_scene", "cannot open the scene file \"" + path + "\" (\"" + rel +
                                  "\" relative to the study file): " + std::strerror(errno));
    engine::read_scene_file(path);  // its errors name the scene file
    scene = engine::read_json_file(path, "scene file");
    label_at = {path, "/fidelity"};
  } else if (base.is_object()) {
    try {
      engine::scene_from_json(base, file);
    } catch (const InputError& e) {
      rethrow_at(e, file, "/base_scene");
    }
    scene = base;
  } else {
    root.fail("base_scene",
              "expected a scene file path or an inline scene object, found " + describe(base));
  }
  to_user_form(scene);

  if (const json* patch = root.raw("scene_overrides")) {
    if (!patch->is_object())
      root.fail("scene_overrides", "expected an object (a merge patch), found " + describe(*patch));
    for (const Alternative& a : kAlternatives) {
      const auto blk = patch->find(a.block);
      if (blk != patch->end() && blk->is_object() && blk->contains(a.key) &&
          !(*blk)[a.key].is_null() && scene.contains(a.block) && scene[a.block].is_object())
        scene[a.block].erase(a.other);
    }
    scene.merge_patch(*patch);
    try {
      engine::scene_from_json(scene, file);
    } catch (const InputError& e) {
      if (patch->contains(json::json_pointer(e.json_path().empty() ? "" : e.json_path())))
        rethrow_at(e, file, "/scene_overrides");
      root.fail("scene_overrides", "the base scene with these overrides is invalid at " +
                                       (e.json_path().empty() ? "/" : e.json_path()) + ": " +
                                       e.message());
    }
    if (patch->contains("fidelity")) label_at = {file, "/scene_overrides/fidelity"};
  }
  // A label must name a level; a scene resolved at one (a dry run's dump) may not be
  // resolved again at the study's level, which would soften its grains a second time.
  const std::string label = engine::scene_from_json(scene, file).fidelity;
  check_fidelity_label(label, label_at.first, label_at.second);
  if (!label.empty() && root.has("fidelity"))
    throw InputError(label_at.first, label_at.second,
                     "the base scene is already resolved at fidelity level \"" + label +
                         "\", and the study's /fidelity in " + file +
                         " would resolve it again (softening its grains twice): give the "
                         "scene without \"fidelity\" or the study without /fidelity");
  return scene;
}

const std::vector<std::pair<std::string, std::string>> kDerivedNames = {
    {"L_b/L", "/baffles/length_ratio"},
    {"W_b/R", "/baffles/width_ratio"},
    {"N_b", "/baffles/count"}};

Parameter read_parameter(const Obj& o, const json& resolved, bool custom) {
  Parameter p;
  if (o.has("name") && o.has("path")) o.fail("path", "give either \"name\" or \"path\", not both");
  if (o.has("name")) {
    std::vector<std::string> names;
    for (const auto& [n, _] : kDerivedNames) names.push_back(n);
    // A JSON pointer under "name" is the likely slip: say where it goes.
    const json& v = *o.raw("name");
    if (v.is_string() && v.get<std::string>().rfind('/', 0) == 0) {
      o.fail("name", "a scene field is varied by its JSON pointer under \"path\" (\"path\": " + v.dump() +
                         "); \"name\" takes one of " + quoted_list(names));
    }
    p.name = o.choice("name", "", names);
    for (const auto& [n, ptr] : kDerivedNames)
      if (n == p.name) p.pointer = ptr;
  } else if (o.has("path")) {
    const json& v = *o.raw("path");
    if (!v.is_string() || v.get<std::string>().empty() || v.get<std::string>()[0] != '/')
      o.fail("path", "expected a JSON pointer such as \"/drum/rpm\", found " + describe(v));
    p.name = p.pointer = v.get<std::string>();
    json::json_pointer canon;
    try {
      canon = json::json_pointer(canonical_pointer(p.pointer));
    } catch (const json::exception&) {
      o.fail("path", "expected a JSON pointer such as \"/drum/rpm\", found " + describe(v));
    }
    if (p.pointer == "/seed")
      o.fail("path", "the seed is set by \"base_seed\" and \"replicates\", not a parameter");
    if (p.pointer.rfind("/derived", 0) == 0)
      o.fail("path", "\"" + p.pointer + "\" is output only (derived from the scene)");
    // Labels, not physics: a point's cache key leaves them out (canonical_scene_json), so
    // every value would be the same point.
    if (p.pointer == "/name" || p.pointer == "/fidelity")
      o.fail("path", "\"" + p.pointer + "\" is a label of the scene, not physics (no part of a point's "
                     "cache key): every value would be the same design point");
    if (!custom && p.pointer.rfind("/baffles/plates", 0) == 0)
      o.fail("path",
             "plates are derived from the arrangement: vary /baffles/count, "
             "length_ratio or width_ratio, or use arrangement \"custom\"");
    if (!resolved.contains(canon))
      o.fail("path", "\"" + p.pointer + "\" is not a field of the resolved scene");
    if (!resolved.at(canon).is_number() && !resolved.at(canon).is_string())
      o.fail("path", "\"" + p.pointer + "\" holds " + describe(resolved.at(canon)) +
                         "; expected a numeric or string field");
  } else {
    o.fail("", "a parameter needs \"name\" (one of \"L_b/L\", \"W_b/R\", \"N_b\") or \"path\"");
  }
  if (resolved.at(json::json_pointer(canonical_pointer(p.pointer))).is_string()) {
    // Categorical: the labels are the values, a point's value is a label's index.
    if (o.has("min") || o.has("max"))
      o.fail(o.has("min") ? "min" : "max", p.name + " is a string field: give \"values\" only");
    const json* v = o.raw("values");
    if (!v || !v->is_array() || v->empty())
      o.fail("values", "expected a non-empty array of strings for the string field " + p.name +
                           (v ? ", found " + describe(*v) : ""));
    for (std::size_t i = 0; i < v->size(); ++i) {
      const json& x = (*v)[i];
      if (!x.is_string())
        o.fail("values/" + std::to_string(i), "expected a string for " + p.name + ", found " +
                                                  describe(x));
      for (const std::string& seen : p.labels)
        if (seen == x.get<std::string>())
          o.fail("values/" + std::to_string(i), "\"" + seen + "\" is listed twice");
      p.labels.push_back(x.get<std::string>());
      p.values.push_back(static_cast<double>(i));
    }
    p.integer = true;
    return p;
  }
  p.integer = resolved.at(json::json_pointer(canonical_pointer(p.pointer))).is_number_integer();
  const std::string kind = p.integer ? "an integer" : "a number";

  auto bound = [&](const char* key) {
    const json& v = *o.raw(key);
    if (!v.is_number() || !std::isfinite(v.get<double>()) || (p.integer && !v.is_number_integer()))
      o.fail(key, "expected " + kind + " for " + p.name + ", found " + describe(v));
    return v.get<double>();
  };
  if (o.has("min") != o.has("max"))
    o.fail(o.has("min") ? "max" : "min", "give both \"min\" and \"max\", or neither");
  if (o.has("min")) {
    p.has_bounds = true;
    p.min = bound("min");
    p.max = bound("max");
    if (!(p.min < p.max))
      o.fail("max", "expected min < max, found min " + fmt(p.min) + ", max " + fmt(p.max));
  }
  if (const json* v = o.raw("values")) {
    if (p.integer && p.has_bounds)
      o.fail("values",
             "give an integer parameter's \"values\" or its \"min\"..\"max\" range, not both");
    if (!v->is_array() || v->empty())
      o.fail("values", "expected a non-empty array of " +
                           std::string(p.integer ? "integers" : "numbers") + ", found " +
                           describe(*v));
    for (std::size_t i = 0; i < v->size(); ++i) {
      const json& x = (*v)[i];
      const std::string at = "values/" + std::to_string(i);
      if (!x.is_number() || !std::isfinite(x.get<double>()) ||
          (p.integer && !x.is_number_integer()))
        o.fail(at, "expected " + kind + " for " + p.name + ", found " + describe(x));
      const double d = x.get<double>();
      if (p.has_bounds && (d < p.min || d > p.max))
        o.fail(at, "expected a value within the bounds [" + fmt(p.min) + ", " + fmt(p.max) +
                       "], found " + fmt(d));
      // As for a string field's labels: a value given twice is one design point listed
      // twice (its rows repeated in every table), most likely a slip.
      for (std::size_t j = 0; j < p.values.size(); ++j)
        if (p.values[j] == d)
          o.fail(at, fmt(d) + " is listed twice (also at values/" + std::to_string(j) + ")");
      p.values.push_back(d);
    }
  } else if (p.integer && p.has_bounds) {
    if (p.max - p.min > 10000) o.fail("max", "an integer range of more than 10000 values");
    for (double k = p.min; k <= p.max; ++k) p.values.push_back(k);
  }
  if (!p.has_bounds && !o.has("values"))
    o.fail("", "parameter " + p.name + " needs \"min\" and \"max\", or \"values\"");
  return p;
}

// Each bound and given value, alone on the base: a range the scene reader rejects is
// reported now, at the parameter, rather than at some point of a long study.
void check_against_base(const Parameter& p, const Obj& o, const json& base,
                        const std::string& file) {
  std::vector<std::pair<std::string, double>> trials;
  if (p.has_bounds) trials = {{"min", p.min}, {"max", p.max}};
  if (o.has("values"))
    for (std::size_t i = 0; i < p.values.size(); ++i)
      trials.push_back({"values/" + std::to_string(i), p.values[i]});
  for (const auto& [key, v] : trials) {
    json scene = base;
    set_field(scene, p.pointer, point_value(p, v, file));
    const std::string shown = value_text(p, v);
    try {
      engine::scene_from_json(scene, file);
    } catch (const InputError& e) {
      o.fail(key, p.name + " = " + shown + " gives an invalid scene: " +
                      (e.json_path().empty() ? "/" : e.json_path()) + ": " + e.message());
    }
  }
}

// A driver's block is optional: absent, every setting takes its default.
const json& block_or_empty(const Obj& root, const char* key) {
  static const json empty = json::object();
  return root.has(key) ? *root.raw(key) : empty;
}

void read_optimise(const Obj& root, Study& s) {
  std::vector<const Parameter*> continuous;
  for (std::size_t i = 0; i < s.parameters.size(); ++i) {
    const Parameter& p = s.parameters[i];
    if (p.integer) continue;  // integers are the outer loop: they have values by now
    if (!p.has_bounds)
      throw InputError(
          s.file, "/parameters/" + std::to_string(i),
          "the optimiser needs \"min\" and \"max\" for the continuous parameter " + p.name);
    continuous.push_back(&p);
  }
  if (continuous.empty())
    root.fail("parameters", "the optimiser needs at least one continuous parameter");
  const Obj o(block_or_empty(root, "optimise"), "/optimise", s.file,
              {"algorithm", "maxeval", "initial_step", "ftol_abs", "xtol_abs", "start"});
  OptimiseSpec& spec = s.optimise;
  spec.algorithm = o.choice("algorithm", spec.algorithm,
                            {"LN_BOBYQA", "LN_SBPLX", "LN_COBYLA", "LN_NELDERMEAD", "GN_DIRECT_L"});
  spec.maxeval = o.integer("maxeval", spec.maxeval, 1);
  spec.ftol_abs = o.number("ftol_abs", spec.ftol_abs, 0.0);
  spec.xtol_abs = o.number("xtol_abs", spec.xtol_abs, 0.0);
  const std::size_t n = continuous.size();
  spec.initial_step = o.numbers("initial_step", n, "continuous parameter");
  for (std::size_t i = 0; i < spec.initial_step.size(); ++i)
    if (!(spec.initial_step[i] > 0.0))
      o.fail("initial_step/" + std::to_string(i),
             "expected a step > 0, found " + fmt(spec.initial_step[i]));
  spec.start = o.numbers("start", n, "continuous parameter");
  spec.start_given = o.has("start");
  for (std::size_t i = 0; i < n; ++i) {
    const Parameter& p = *continuous[i];
    if (!o.has("start")) {
      spec.start.push_back(0.5 * (p.min + p.max));
    } else if (spec.start[i] < p.min || spec.start[i] > p.max) {
      o.fail("start/" + std::to_string(i), "expected a start within the bounds of " + p.name +
                                               " [" + fmt(p.min) + ", " + fmt(p.max) + "], found " +
                                               fmt(spec.start[i]));
    }
  }
}

// "points": each an array with one entry per parameter, each entry one of that
// parameter's values (a label for a categorical one); the point must give a valid scene.
// "the point <name = value, ...> [at fidelity "<level>"] gives an invalid scene: <why>".
std::string invalid_point_message(const Study& s, const std::vector<double>& values,
                                  const InputError& e) {
  std::string shown;
  for (std::size_t i = 0; i < values.size(); ++i)
    shown += (i ? ", " : "") + s.parameters[i].name + " = " + value_text(s.parameters[i], values[i]);
  return "the point " + shown + (s.fidelity.empty() ? "" : " at fidelity \"" + s.fidelity + "\"") +
         " gives an invalid scene: " + (e.json_path().empty() ? "/" : e.json_path()) + ": " +
         e.message();
}

void read_sweep(const Obj& root, Study& s) {
  const Obj o(block_or_empty(root, "sweep"), "/sweep", s.file, {"points"});
  const json* pts = o.raw("points");
  if (!pts) return;
  if (!pts->is_array() || pts->empty())
    o.fail("points", "expected a non-empty array of points, found " + describe(*pts));
  const std::size_t n = s.parameters.size();
  for (std::size_t k = 0; k < pts->size(); ++k) {
    std::string at = "points/" + std::to_string(k);
    int replicates = s.replicates;
    const json* entry = &(*pts)[k];
    if (entry->is_object()) {
      const Obj po(*entry, "/sweep/" + at, s.file, {"values", "replicates"});
      replicates = po.integer("replicates", replicates, 1);
      entry = &po.required("values");
      at += "/values";
    }
    const json& pt = *entry;
    if (!pt.is_array() || pt.size() != n)
      o.fail(at, "expected an array of " + std::to_string(n) + " values (one per parameter), found " +
                     describe(pt));
    std::vector<double> values;
    for (std::size_t i = 0; i < n; ++i) {
      const Parameter& p = s.parameters[i];
      const json& x = pt[i];
      const std::string here = at + "/" + std::to_string(i);
      double v = NAN;
      for (std::size_t c = 0; c < p.values.size(); ++c) {
        const bool same = p.labels.empty() ? x.is_number() && x.get<double>() == p.values[c]
                                           : x.is_string() && x.get<std::string>() == p.labels[c];
        if (same) v = p.values[c];
      }
      // An integer parameter takes JSON integers here as in its "values" (2.0 was taken for
      // N_b = 2 in a point but refused in the list: a review, session 36).
      if (p.integer && p.labels.empty() && !x.is_number_integer()) v = NAN;
      if (std::isnan(v))
        o.fail(here, "expected one of the values of " + p.name + " (its \"values\" list" +
                         (p.integer && p.labels.empty() ? ", integers" : "") + "), found " + describe(x));
      values.push_back(v);
    }
    // Resolved as the evaluator will (at the study's fidelity), reported at the point.
    try {
      scene_for_point(s, values, s.base_seed);
    } catch (const InputError& e) {
      o.fail(at, invalid_point_message(s, values, e));
    }
    s.sweep.points.push_back(values);
    s.sweep.replicates.push_back(replicates);
  }
}

}  // namespace

std::string value_text(const Parameter& p, double value) {
  if (!p.labels.empty() && value >= 0.0 && value < static_cast<double>(p.labels.size()) &&
      value == std::round(value))
    return p.labels[static_cast<std::size_t>(value)];
  return fmt(value);
}

const char* to_string(Driver d) {
  switch (d) {
    case Driver::Optimise:
      return "optimise";
    case Driver::Sweep:
      return "sweep";
    case Driver::Sample:
      return "sample";
  }
  return "?";
}

namespace {
void check_points_together(const Study& s);

// A study's evaluations (points x replicates; an optimisation's maxeval x replicates per
// level) are listed in memory: a sweep of four integer ranges of 10,000 values each (1e16
// points), or replicates of 1e9, ran out of memory before anything was said (a review,
// session 34). Refused past kMaxEvaluations, at the field that sets the count.
constexpr long double kMaxEvaluations = 1e6;
void check_evaluation_count(const Study& s) {
  long double n = s.replicates;
  std::string where = "/parameters";
  if (s.driver == Driver::Sweep && !s.sweep.points.empty()) {
    n = 0;
    for (const int r : s.sweep.replicates) n += r;
    where = "/sweep/points";
  } else if (s.driver == Driver::Sweep) {
    for (const Parameter& p : s.parameters) n *= static_cast<long double>(std::max<std::size_t>(1, p.values.size()));
  } else if (s.driver == Driver::Sample) {
    n *= s.sample.points;
    where = "/sample/points";
  } else {
    n *= s.optimise.maxeval;
    for (const Parameter& p : s.parameters)
      if (p.integer) n *= static_cast<long double>(std::max<std::size_t>(1, p.values.size()));
    where = "/optimise/maxeval";
  }
  if (s.replicates > kMaxEvaluations && where == "/parameters") where = "/replicates";
  if (n > kMaxEvaluations) {
    char count[64];
    std::snprintf(count, sizeof count, "%.3Lg", n);
    throw InputError(s.file, where,
                     "expected at most " + std::to_string(static_cast<long long>(kMaxEvaluations)) +
                         " evaluations (points x replicates) in one study, found " +
                         count + ": split it into several studies (they may share one cache)");
  }
}
}  // namespace

Study read_study_file(const std::string& path) {
  Study s;
  s.file = path;
  const json j = engine::read_json_file(path, "study file");
  // A scene file given where a study is expected (its drum or particles block, no driver):
  // say so, rather than list the study's keys against the scene's first one.
  if (j.is_object() && !j.contains("driver") && !j.contains("base_scene") &&
      (j.contains("drum") || j.contains("particles") || j.contains("baffles"))) {
    throw engine::InputError(path, "",
                             "expected a study file (driver, parameters, base_scene, ...), found a scene "
                             "file (it has a drum, particles or baffles block): run one scene with "
                             "`tumbler run`, or write a study whose base_scene is this file");
  }
  const Obj root(j, "", path,
                 {"name", "base_scene", "scene_overrides", "parameters", "objective", "backend",
                  "replicates", "base_seed", "cache_dir", "driver", "optimise", "sweep", "sample",
                  "fidelity"});
  s.name = root.string("name", fs::path(path).stem().string());
  if (!engine::usable_as_directory_name(s.name))
    root.fail("name", std::string(engine::kDirectoryNameRule) + ", found " + nlohmann::json(s.name).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
  s.objective =
      root.choice("objective", s.objective, {"t90_fit", "t90_raw", "t95_fit", "t95_raw", "k"});
  s.backend = root.choice("backend", s.backend, {"cpu", "cuda", "auto"});
  s.replicates = root.integer("replicates", s.replicates, 1);
  s.base_seed = root.seed("base_seed", s.base_seed);
  s.cache_dir = root.string("cache_dir", s.cache_dir);
  root.required("driver");
  const std::string driver = root.choice("driver", "", {"optimise", "sweep", "sample"});
  s.driver = driver == "optimise" ? Driver::Optimise
             : driver == "sweep"  ? Driver::Sweep
                                  : Driver::Sample;
  for (const char* block : {"optimise", "sweep", "sample"})
    if (root.has(block) && driver != block)
      root.fail(block, std::string("the \"") + block + "\" block belongs to driver \"" + block +
                           "\", but the driver is \"" + driver +
                           "\"; remove it or change \"driver\"");

  s.base_scene = read_base_scene(root, path);
  const json resolved = engine::scene_to_json(engine::scene_from_json(s.base_scene, path));
  if (root.has("fidelity")) {
    const json& f = *root.raw("fidelity");
    if (!f.is_string()) root.fail("fidelity", "expected a fidelity level name, found " + describe(f));
    const FidelityLevel& level = fidelity_level(f.get<std::string>(), path, "/fidelity");
    s.fidelity = level.name;
    try {
      apply_fidelity(level, s.base_scene, path);
    } catch (const InputError& e) {
      root.fail("fidelity", "level \"" + level.name + "\" gives an invalid base scene: " +
                                (e.json_path().empty() ? "/" : e.json_path()) + ": " + e.message());
    }
  }

  const json* sweep_block = root.raw("sweep");
  const bool has_explicit_points = s.driver == Driver::Sweep && sweep_block &&
                                   sweep_block->is_object() && sweep_block->contains("points");
  const json& params = root.required("parameters");
  if (!params.is_array() || params.empty())
    root.fail("parameters", "expected a non-empty array of parameters, found " + describe(params));
  std::set<std::string> fields;
  for (std::size_t i = 0; i < params.size(); ++i) {
    const Obj o(params[i], "/parameters/" + std::to_string(i), path,
                {"name", "path", "min", "max", "values"});
    Parameter p = read_parameter(o, resolved, is_custom(s.base_scene));
    if (!fields.insert(canonical_pointer(p.pointer)).second)
      o.fail("", "a second parameter for the field " + canonical_pointer(p.pointer));
    // Fill and count are two fields that set one number, the particle count; varied
    // together, the later one won and the table showed values of the other never run (a
    // review, session 36).
    if ((p.pointer == "/particles/fill" || p.pointer == "/particles/count") &&
        !fields.insert("the particle count").second)
      o.fail("path", "a second parameter for the particle count: /particles/fill and /particles/count both "
                     "set it; vary one of them");
    for (const std::string& field : fidelity_fields())
      if (!s.fidelity.empty() && canonical_pointer(p.pointer) == field)
        o.fail("path", "fidelity level \"" + s.fidelity + "\" sets " + field +
                           "; a study at a fidelity level may not also vary it");
    // A sweep of explicit points is checked point by point below: its values need only be
    // valid together (traditional baffles with length_ratio 1, alternate ones with 0.75).
    if (!has_explicit_points) check_against_base(p, o, s.base_scene, path);
    s.parameters.push_back(std::move(p));
  }

  if (s.driver == Driver::Optimise) read_optimise(root, s);
  if (s.driver == Driver::Sweep) read_sweep(root, s);
  for (std::size_t i = 0; s.driver == Driver::Sweep && i < s.parameters.size(); ++i)
    if (s.parameters[i].values.empty())
      throw InputError(path, "/parameters/" + std::to_string(i),
                       "a sweep needs \"values\" for " + s.parameters[i].name);
  if (s.driver == Driver::Sample) {
    for (std::size_t i = 0; i < s.parameters.size(); ++i)
      if (!s.parameters[i].integer && !s.parameters[i].has_bounds)
        throw InputError(path, "/parameters/" + std::to_string(i),
                         "a sample needs \"min\" and \"max\" for the continuous parameter " +
                             s.parameters[i].name);
    const Obj o(block_or_empty(root, "sample"), "/sample", path, {"method", "points", "seed"});
    s.sample.method = o.choice("method", s.sample.method, {"lhs", "sobol"});
    s.sample.points = o.integer("points", s.sample.points, 1);
    s.sample.seed = o.seed("seed", s.sample.seed);
  }
  check_evaluation_count(s);  // before check_points_together, which visits the corners
  check_points_together(s);
  // Replicate r runs seed base_seed + r: the last seed must not wrap past 2^64 - 1 to 0
  // (the seed of another replicate set).
  int most = s.replicates;
  for (const int r : s.sweep.replicates) most = std::max(most, r);
  if (static_cast<std::uint64_t>(most - 1) > std::numeric_limits<std::uint64_t>::max() - s.base_seed) {
    root.fail("base_seed", "expected base_seed + replicates - 1 <= 18446744073709551615 (replicate r runs seed "
                           "base_seed + r), found base_seed " + std::to_string(s.base_seed) + " with " +
                               std::to_string(most) + " replicates");
  }
  return s;
}

namespace {

// A point's scene JSON with its seed set, at the study's fidelity level, resolved (an
// InputError from `source` if it is out of range): the last steps of every study point.
engine::Scene resolved_at_fidelity(const Study& s, json scene, std::uint64_t seed, const std::string& source) {
  scene["seed"] = seed;
  if (!s.fidelity.empty())
    scene = apply_fidelity(fidelity_level(s.fidelity, s.file, "/fidelity"), scene, source);
  return engine::scene_from_json(scene, source);
}

}  // namespace

engine::Scene scene_for_point(const Study& s, const std::vector<double>& values,
                              std::uint64_t seed) {
  if (values.size() != s.parameters.size())
    throw std::invalid_argument("scene_for_point: " + std::to_string(values.size()) +
                                " values for " + std::to_string(s.parameters.size()) +
                                " parameters");
  const std::string source = s.file + " point";
  json scene = s.base_scene;
  for (std::size_t i = 0; i < values.size(); ++i)
    set_field(scene, s.parameters[i].pointer, point_value(s.parameters[i], values[i], source));
  return resolved_at_fidelity(s, std::move(scene), seed, source);
}

engine::Scene base_scene_of(const Study& s) {
  return resolved_at_fidelity(s, s.base_scene, s.base_seed, s.file + " base scene");
}

bool is_study_json(const json& j) {
  return j.is_object() && (j.contains("driver") || j.contains("base_scene"));
}

namespace {

// Each value alone on the base (check_against_base) does not make every combination
// valid: a smaller diameter with a time step given by hand, say, can pass the step limit
// alone and break it together. So every point the driver can ask for is resolved now, at
// its fidelity level, as the evaluator will: the whole table of a full-factorial sweep
// (explicit points are resolved by read_sweep, which reports them at their pointer), and
// for optimise and sample every combination of the integer
// values with the corners of the continuous bounds (the scene reader's limits are bounds
// on single fields or monotone in each, so the corners are where a range breaks them).
// Resolving a scene is cheap; past kMaxChecked combinations only the first are checked.
constexpr std::size_t kMaxChecked = 2000;

void check_points_together(const Study& s) {
  if (s.driver == Driver::Sweep && !s.sweep.points.empty()) return;  // read_sweep did
  std::vector<std::vector<double>> points;
  std::vector<std::vector<double>> axes;
  for (const Parameter& p : s.parameters) {
    if (p.values.empty() && !p.has_bounds) return;  // reported elsewhere, if at all
    if (s.driver == Driver::Sweep || p.integer || !p.has_bounds)
      axes.push_back(p.values);
    else
      axes.push_back({p.min, p.max});
  }
  for (const auto& a : axes)
    if (a.empty()) return;
  std::vector<std::size_t> at(axes.size(), 0);
  for (bool more = true; more && points.size() < kMaxChecked;) {
    std::vector<double> v;
    for (std::size_t i = 0; i < axes.size(); ++i) v.push_back(axes[i][at[i]]);
    points.push_back(std::move(v));
    more = false;
    for (std::size_t i = axes.size(); i-- > 0;) {
      if (++at[i] < axes[i].size()) {
        more = true;
        break;
      }
      at[i] = 0;
    }
  }
  for (const std::vector<double>& v : points) {
    try {
      scene_for_point(s, v, s.base_seed);
    } catch (const InputError& e) {
      throw InputError(s.file, "/parameters", invalid_point_message(s, v, e));
    }
  }
}

}  // namespace

}  // namespace study
