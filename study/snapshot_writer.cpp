#include "study/snapshot_writer.hpp"

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "study/hdf5_file.hpp"

namespace study {
namespace {

std::string frame_name(std::size_t i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu", i);
  return buf;
}

std::vector<double> flatten(const std::vector<engine::Vec3>& v) {
  std::vector<double> out;
  out.reserve(3 * v.size());
  for (const engine::Vec3& p : v) {
    out.push_back(p.x);
    out.push_back(p.y);
    out.push_back(p.z);
  }
  return out;
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

SnapshotWriter::SnapshotWriter(const std::string& dir, const std::string& basename)
    : basename_(basename) {
  if (basename.empty() || basename.find_first_of("/:") != std::string::npos)
    throw std::invalid_argument("SnapshotWriter: bad basename '" + basename + "'");
  const std::filesystem::path d(dir);
  h5_path_ = (d / (basename + ".h5")).string();
  xdmf_path_ = (d / (basename + ".xdmf")).string();

  auto held = h5::lock();
  std::error_code ec;
  std::filesystem::remove(h5_path_, ec);
  std::filesystem::remove(xdmf_path_, ec);
  h5::File f = h5::File::create(h5_path_);
  f.create_group("frames");
  f.close();
  write_xdmf();  // an empty collection, so the .xdmf exists from the start
}

void SnapshotWriter::write(const engine::Snapshot& s) {
  const std::size_t n = s.position.size();
  auto bad = [&](const char* what, std::size_t got) {
    return std::invalid_argument("SnapshotWriter: " + std::string(what) + " has " +
                                 std::to_string(got) + " entries for " + std::to_string(n) +
                                 " particles");
  };
  if (s.radius.size() != n) throw bad("radius", s.radius.size());
  if (s.species.size() != n) throw bad("species", s.species.size());
  if (s.id.size() != n) throw bad("id", s.id.size());
  if (!s.velocity.empty() && s.velocity.size() != n) throw bad("velocity", s.velocity.size());
  if (!s.angular_velocity.empty() && s.angular_velocity.size() != n)
    throw bad("angular_velocity", s.angular_velocity.size());

  // The index is taken before writing: a frame that failed half-way keeps its group
  // name, and the next frame does not collide with it (the .xdmf never lists it).
  const Frame frame{next_index_++, s.time, n, !s.velocity.empty(),
                    !s.angular_velocity.empty()};
  auto held = h5::lock();
  {
    h5::File f = h5::File::open_read_write(h5_path_);
    h5::Group g = f.open_group("frames").create_group(frame_name(frame.index));
    g.write_double_attribute("time", s.time);
    g.write_int64_attribute("step", s.step);
    g.write_double_attribute("drum_angle", s.drum_angle);
    g.write_doubles_2d("position", flatten(s.position), 3);
    if (frame.velocity) g.write_doubles_2d("velocity", flatten(s.velocity), 3);
    if (frame.angular_velocity)
      g.write_doubles_2d("angular_velocity", flatten(s.angular_velocity), 3);
    g.write_doubles("radius", s.radius);
    g.write_uint8s("species", s.species);
    g.write_uint32s("id", s.id);
    f.flush();
    f.close();
  }
  frames_.push_back(frame);
  write_xdmf();
}

void SnapshotWriter::write_xdmf() const {
  // Paths inside the .xdmf are relative to it: the pair can be moved together.
  const std::string h5_name = xml_escape(basename_ + ".h5");
  std::ostringstream x;
  x.precision(17);  // times round-trip exactly
  x << "<?xml version=\"1.0\" ?>\n"
       "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
       "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n"
       "  <Domain>\n"
       "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const Frame& f : frames_) {
    const std::string name = frame_name(f.index);
    const std::string where = h5_name + ":/frames/" + name + "/";
    auto item = [&](const std::string& dims, const char* type, int precision,
                    const char* dataset) {
      x << "          <DataItem Dimensions=\"" << dims << "\" NumberType=\"" << type
        << "\" Precision=\"" << precision << "\" Format=\"HDF\">" << where << dataset
        << "</DataItem>\n";
    };
    auto attribute = [&](const char* dataset, const char* kind, const std::string& dims,
                         const char* type, int precision) {
      x << "        <Attribute Name=\"" << dataset << "\" AttributeType=\"" << kind
        << "\" Center=\"Node\">\n";
      item(dims, type, precision, dataset);
      x << "        </Attribute>\n";
    };
    const std::string n = std::to_string(f.particles);
    const std::string n3 = n + " 3";
    // Polyvertex without connectivity: one vertex cell per point, in order.
    x << "      <Grid Name=\"frame_" << name << "\" GridType=\"Uniform\">\n"
      << "        <Time Value=\"" << f.time << "\"/>\n"
      << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
      << "\" NodesPerElement=\"1\"/>\n"
      << "        <Geometry GeometryType=\"XYZ\">\n";
    item(n3, "Float", 8, "position");
    x << "        </Geometry>\n";
    attribute("species", "Scalar", n, "UChar", 1);
    attribute("radius", "Scalar", n, "Float", 8);
    attribute("id", "Scalar", n, "UInt", 4);
    if (f.velocity) attribute("velocity", "Vector", n3, "Float", 8);
    if (f.angular_velocity) attribute("angular_velocity", "Vector", n3, "Float", 8);
    x << "      </Grid>\n";
  }
  x << "    </Grid>\n"
       "  </Domain>\n"
       "</Xdmf>\n";

  const std::string text = x.str();
  write_file_atomically(xdmf_path_, text.data(), text.size());
}

}  // namespace study
