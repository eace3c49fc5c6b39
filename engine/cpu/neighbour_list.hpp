#pragma once
// Verlet neighbour list for the CPU backend, with the per-contact tangential history.
//
// Row i lists every j with |x_i - x_j| < R_i + R_j + skin at build time, sorted by the
// partner's persistent id. Sorting by id makes the force sum's order independent of how
// often the list is rebuilt and of how the particles are ordered in memory, so results
// are bit-identical either way. The history of a contact lives beside its entry and is
// carried to the new row at every rebuild by matching partner ids (never array indices).
#include <cstdint>
#include <vector>

#include "engine/core/vec3.hpp"

namespace engine {

class NeighbourList {
 public:
  // Builds the rows for the current positions, carrying history from the previous rows.
  void build(const std::vector<Vec3>& x, const std::vector<double>& radius,
             const std::vector<std::uint32_t>& id, double skin);

  // Reorders the rows after the particles were permuted: new particle p was old perm[p].
  void permute_rows(const std::vector<std::uint32_t>& perm);

  // Forgets every contact (new particle state).
  void clear();

  int stride() const { return stride_; }
  int count(std::size_t i) const { return count_[i]; }
  int max_count() const;
  std::uint32_t* index_row(std::size_t i) { return &index_[i * stride_]; }
  Vec3* history_row(std::size_t i) { return &history_[i * stride_]; }
  const std::uint32_t* partner_row(std::size_t i) const { return &partner_[i * stride_]; }
  const Vec3* history_row(std::size_t i) const { return &history_[i * stride_]; }

 private:
  int stride_ = 0;
  std::vector<int> count_;
  std::vector<std::uint32_t> index_;    // partner's array index (valid until a reorder)
  std::vector<std::uint32_t> partner_;  // partner's persistent id
  std::vector<Vec3> history_;           // tangential displacement delta_s of the contact
};

// A uniform grid of cubic cells over the particles' bounding box, filled by counting sort.
struct CellGrid {
  double origin[3] = {0, 0, 0};
  double cell = 1.0;
  int dims[3] = {1, 1, 1};
  std::vector<std::uint32_t> cell_start;  // size cells + 1
  std::vector<std::uint32_t> sorted;      // particle indices ordered by cell
  std::vector<std::uint32_t> cell_of;     // cell of each particle

  void build(const std::vector<Vec3>& x, double min_cell);
  int cell_coord(double v, int axis) const;
};

}  // namespace engine
