#pragma once
// The bookkeeping of the device's reorder by cell (engine/cuda/reorder_kernels.cuh), host
// and device, so that the CPU tests check the same functions the kernels run
// (tests/test_cell_order.cpp): each particle's new place, the move of one element of a
// column, and how the columns are packed into passes over the scratch buffers.
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"

namespace engine::cuda {

// One per-particle array to move: `bytes` per particle (4, 8 or 24). A translated column
// holds array indices of particles (the neighbour rows' partners), which are mapped to
// their new places as they move.
struct PermuteColumn {
  void* data = nullptr;
  void* scratch = nullptr;  // where the pass puts it in the new order (n elements)
  int bytes = 0;
  int translate = 0;
};

// Three scratch arrays of n x 24 bytes (the state buffers the next step writes) hold, per
// pass, 3 columns of 24 bytes, 9 of 8 or 18 of 4.
constexpr int kScratchArrays = 3;
constexpr int kScratchBytes = 24;  // per particle and scratch array
constexpr int kPassColumns = kScratchArrays * kScratchBytes / 4;
struct PermutePass {
  PermuteColumn column[kPassColumns];
  int count = 0;
};

// The new index of a particle of id `own` in cell range [lo, hi) of the counting sort's
// `sorted` (array indices by cell): the cell's start plus the number of its particles of
// smaller id. The order then depends only on the positions and ids, not on the order in
// which the counting sort's atomics filled the cell.
TUMBLER_HD int place_in_cell(const unsigned* id, const unsigned* sorted, int lo, int hi, unsigned own) {
  int before = 0;
  for (int s = lo; s < hi; ++s) before += id[sorted[s]] < own ? 1 : 0;
  return lo + before;
}

// Element i of the column to scratch[place[i]] (a translated index v to place[v]).
TUMBLER_HD void move_to_scratch(const PermuteColumn& col, const int* place, int n, int i) {
  const int to = place[i];
  if (col.bytes == 4) {
    unsigned v = static_cast<const unsigned*>(col.data)[i];
    // A slot past a row's end holds a stale index (< n) or 0: translated all the same.
    if (col.translate && v < static_cast<unsigned>(n)) v = static_cast<unsigned>(place[v]);
    static_cast<unsigned*>(col.scratch)[to] = v;
  } else if (col.bytes == 8) {
    static_cast<unsigned long long*>(col.scratch)[to] = static_cast<const unsigned long long*>(col.data)[i];
  } else {
    static_cast<Vec3*>(col.scratch)[to] = static_cast<const Vec3*>(col.data)[i];
  }
}

// Element i of the column back from scratch (now in the new order).
TUMBLER_HD void copy_from_scratch_element(const PermuteColumn& col, int i) {
  if (col.bytes == 4) {
    static_cast<unsigned*>(col.data)[i] = static_cast<const unsigned*>(col.scratch)[i];
  } else if (col.bytes == 8) {
    static_cast<unsigned long long*>(col.data)[i] = static_cast<const unsigned long long*>(col.scratch)[i];
  } else {
    static_cast<Vec3*>(col.data)[i] = static_cast<const Vec3*>(col.scratch)[i];
  }
}

// The columns (data, bytes, translate; scratch unset) in passes over the scratch arrays
// (each n x kScratchBytes bytes). A scratch array holds columns of one size only, so every
// column in it is aligned to its element size whatever n is. Every column lands in exactly
// one pass; the passes run one after another (each pass's copy back before the next
// pass's moves).
inline std::vector<PermutePass> permute_passes(const std::vector<PermuteColumn>& columns,
                                               void* const scratch[kScratchArrays], std::size_t n) {
  std::vector<PermutePass> passes;
  // The columns by size, largest first, so that a pass fills its arrays in turn.
  std::vector<PermuteColumn> ordered;
  for (const PermuteColumn& c : columns) {
    if (c.bytes != 4 && c.bytes != 8 && c.bytes != kScratchBytes) {
      throw std::invalid_argument("permute_passes: a column of " + std::to_string(c.bytes) +
                                  " bytes per particle (4, 8 or 24 move)");
    }
  }
  for (const int bytes : {kScratchBytes, 8, 4}) {
    for (const PermuteColumn& c : columns) {
      if (c.bytes == bytes) ordered.push_back(c);
    }
  }
  int array = kScratchArrays;  // no pass open
  int used = 0;                // columns in the open scratch array
  int size = 0;                // their size
  for (PermuteColumn c : ordered) {
    const int fit = kScratchBytes / c.bytes;
    if (array < kScratchArrays && (c.bytes != size || used == fit)) {
      ++array;  // the next scratch array of this pass
      used = 0;
    }
    if (array >= kScratchArrays) {
      passes.emplace_back();
      array = 0;
      used = 0;
    }
    size = c.bytes;
    c.scratch = static_cast<char*>(scratch[array]) + static_cast<std::size_t>(used) * n * c.bytes;
    ++used;
    PermutePass& p = passes.back();
    p.column[p.count++] = c;
  }
  return passes;
}

}  // namespace engine::cuda
