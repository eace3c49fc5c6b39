// Snapshot series (study/snapshot_writer.hpp): frames read back exactly, and the .xdmf
// names every frame's datasets with the right shapes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "study/hdf5_file.hpp"
#include "study/snapshot_writer.hpp"

namespace {

namespace fs = std::filesystem;

struct SnapshotDir {
  fs::path path;
  SnapshotDir() {
    static int counter = 0;
    std::random_device rd;
    path = fs::temp_directory_path() /
           ("tumbler_snapshot_test_" + std::to_string(::getpid()) + "_" +
            std::to_string(counter++) + "_" + std::to_string(rd()));
    fs::create_directories(path);
  }
  ~SnapshotDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Frame f of 5 particles; odd frames carry no velocities.
engine::Snapshot frame(int f) {
  engine::Snapshot s;
  s.step = 1000 * f;
  s.time = 0.1 * f - 0.05;
  s.drum_angle = 0.3 * f;
  for (int i = 0; i < 5; ++i) {
    s.position.push_back({0.01 * i + f, -0.02 * i, 1.0 / (3.0 + i + f)});
    if (f % 2 == 0) s.velocity.push_back({1e-3 * i, 2.5 * f, -1.0 / 7.0});
    s.radius.push_back(0.001 + 1e-5 * i);
    s.species.push_back(static_cast<std::uint8_t>((i + f) % 2));
    s.id.push_back(static_cast<std::uint32_t>(100 + i * 7 + f));
  }
  return s;
}

std::vector<double> flat(const std::vector<engine::Vec3>& v) {
  std::vector<double> out;
  for (const auto& p : v) out.insert(out.end(), {p.x, p.y, p.z});
  return out;
}

std::size_t count(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t at = text.find(needle); at != std::string::npos;
       at = text.find(needle, at + needle.size()))
    ++n;
  return n;
}

TEST(SnapshotWriter, FramesReadBackExactly) {
  SnapshotDir dir;
  study::SnapshotWriter w(dir.path.string(), "particles");
  for (int f = 0; f < 3; ++f) w.write(frame(f));
  EXPECT_EQ(w.frames(), 3u);

  study::h5::File file = study::h5::File::open_read_only((dir.path / "particles.h5").string());
  const study::h5::Group frames = file.open_group("frames");
  for (int f = 0; f < 3; ++f) {
    SCOPED_TRACE(f);
    const engine::Snapshot s = frame(f);
    const study::h5::Group g = frames.open_group("00000" + std::to_string(f));
    EXPECT_EQ(g.read_double_attribute("time"), s.time);
    EXPECT_EQ(g.read_int64_attribute("step"), s.step);
    EXPECT_EQ(g.read_double_attribute("drum_angle"), s.drum_angle);
    EXPECT_EQ(g.read_doubles_2d("position", 3), flat(s.position));
    EXPECT_EQ(g.exists("velocity"), !s.velocity.empty());
    if (!s.velocity.empty()) {
      EXPECT_EQ(g.read_doubles_2d("velocity", 3), flat(s.velocity));
    }
    EXPECT_FALSE(g.exists("angular_velocity"));
    EXPECT_EQ(g.read_doubles("radius"), s.radius);
    EXPECT_EQ(g.read_uint8s("species"), s.species);
    EXPECT_EQ(g.read_uint32s("id"), s.id);
    EXPECT_EQ(g.open_dataset("position").dims(), (std::vector<hsize_t>{5, 3}));
  }
  EXPECT_FALSE(frames.exists("000003"));
  // Shape is checked on read.
  EXPECT_THROW(frames.open_group("000000").read_doubles_2d("position", 2), study::Hdf5Error);
  EXPECT_THROW(frames.open_group("000000").read_doubles("position"), study::Hdf5Error);
}

TEST(SnapshotWriter, XdmfListsEveryFrame) {
  SnapshotDir dir;
  study::SnapshotWriter w(dir.path.string(), "particles");
  for (int f = 0; f < 3; ++f) w.write(frame(f));

  std::ifstream in(dir.path / "particles.xdmf");
  std::stringstream text;
  text << in.rdbuf();
  const std::string x = text.str();

  EXPECT_EQ(x.rfind("<?xml", 0), 0u);
  EXPECT_NE(x.find("<Xdmf Version=\"3.0\""), std::string::npos);
  EXPECT_NE(x.find("CollectionType=\"Temporal\""), std::string::npos);
  EXPECT_EQ(count(x, "GridType=\"Uniform\""), 3u);
  EXPECT_EQ(count(x, "<Grid "), 4u);  // the collection and 3 frames
  EXPECT_EQ(count(x, "</Grid>"), 4u);
  EXPECT_EQ(count(x, "<DataItem"), count(x, "</DataItem>"));
  EXPECT_EQ(count(x, "TopologyType=\"Polyvertex\" NumberOfElements=\"5\""), 3u);
  for (int f = 0; f < 3; ++f) {
    const std::string base = "particles.h5:/frames/00000" + std::to_string(f) + "/";
    EXPECT_NE(x.find("Dimensions=\"5 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" +
                     base + "position<"),
              std::string::npos)
        << f;
    EXPECT_NE(x.find("Dimensions=\"5\" NumberType=\"UChar\" Precision=\"1\" Format=\"HDF\">" +
                     base + "species<"),
              std::string::npos);
    EXPECT_NE(x.find(base + "radius<"), std::string::npos);
    EXPECT_NE(x.find(base + "id<"), std::string::npos);
    EXPECT_EQ(x.find(base + "velocity<") != std::string::npos, f % 2 == 0);
  }
  EXPECT_NE(x.find("<Time Value=\"-0.050000000000000003\"/>"), std::string::npos);
  EXPECT_EQ(count(x, "<Attribute Name=\"velocity\" AttributeType=\"Vector\""), 2u);

  // Only the two files: the .xdmf temporaries were renamed away.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir.path)) names.push_back(e.path().filename());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"particles.h5", "particles.xdmf"}));
}

TEST(SnapshotWriter, NewWriterStartsANewSeries) {
  SnapshotDir dir;
  {
    study::SnapshotWriter w(dir.path.string(), "s");
    for (int f = 0; f < 3; ++f) w.write(frame(f));
  }
  study::SnapshotWriter w(dir.path.string(), "s");
  w.write(frame(1));
  study::h5::File file = study::h5::File::open_read_only(w.h5_path());
  EXPECT_TRUE(file.open_group("frames").exists("000000"));
  EXPECT_FALSE(file.open_group("frames").exists("000001"));
}

TEST(SnapshotWriter, RejectsInconsistentSnapshots) {
  SnapshotDir dir;
  study::SnapshotWriter w(dir.path.string(), "s");
  engine::Snapshot s = frame(0);
  s.radius.pop_back();
  EXPECT_THROW(w.write(s), std::invalid_argument);
  EXPECT_EQ(w.frames(), 0u);
  EXPECT_THROW(study::SnapshotWriter(dir.path.string(), "a:b"), std::invalid_argument);
}

}  // namespace
