#pragma once
// study::SnapshotWriter: particle snapshots for viewing in ParaView. Frames go to
// DIR/basename.h5 as
//   /frames/000000, /frames/000001, ...   one group per frame, attributes time [s]
//                                         (mixing clock), step, drum_angle [rad]
//     position          N x 3 double [m]
//     velocity          N x 3 double [m/s]    (only if the snapshot has velocities)
//     angular_velocity  N x 3 double [rad/s]  (only if the snapshot has them)
//     radius            N double [m]
//     species           N uint8 (0 = A, 1 = B)
//     id                N uint32
// and DIR/basename.xdmf (XDMF 3) describes them as a temporal collection of Polyvertex
// grids, so ParaView opens the .xdmf and plays the frames.
//
// Robustness: the HDF5 file is reopened, appended to and closed for every frame, and the
// .xdmf is rewritten atomically (temp + rename) only after that close, so a run killed
// between frames leaves a readable file whose .xdmf lists only complete frames. (A kill
// during a frame's write may damage that file; HDF5 without SWMR offers nothing better.)
#include <cstddef>
#include <string>
#include <vector>

#include "engine/simulation.hpp"

namespace study {

class SnapshotWriter {
 public:
  // Starts a new series: an existing DIR/basename.h5 / .xdmf is replaced. `dir` must
  // exist; `basename` may not contain '/', ':' (the XDMF file:path separator) or be empty.
  SnapshotWriter(const std::string& dir, const std::string& basename);

  // Appends one frame. Throws std::invalid_argument when the per-particle arrays differ in
  // length (velocity and angular_velocity may be empty), Hdf5Error on I/O failure.
  void write(const engine::Snapshot& s);

  std::size_t frames() const { return frames_.size(); }  // written completely
  const std::string& h5_path() const { return h5_path_; }
  const std::string& xdmf_path() const { return xdmf_path_; }

 private:
  struct Frame {
    std::size_t index;  // NNNNNN of /frames/NNNNNN
    double time;
    std::size_t particles;
    bool velocity;
    bool angular_velocity;
  };
  void write_xdmf() const;

  std::string basename_;
  std::string h5_path_;
  std::string xdmf_path_;
  std::vector<Frame> frames_;  // complete frames, listed in the .xdmf
  std::size_t next_index_ = 0;
};

}  // namespace study
