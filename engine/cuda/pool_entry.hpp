#pragma once
// The bookkeeping of the pooled contact evaluation (engine/cuda/step_kernels.cuh,
// pooled_contacts), host and device, so that the CPU tests check the same function the
// kernel runs (tests/test_pool_entry.cpp). A warp's tiles lay their task queues end to
// end: tile t holds entries [end[t-1], end[t]) (end: the inclusive prefix of the tiles'
// task counts, end[-1] = 0). Entry g of that list belongs to the first tile whose end
// exceeds g (tiles without tasks are skipped), at place g - end[t-1] of its queue.
#include "engine/core/hd.hpp"

namespace engine::cuda {

struct PoolEntry {
  int tile;   // index into end[] (0 .. tiles - 1)
  int place;  // position in that tile's queue
};

// end[0 .. tiles-1] non-decreasing, 0 <= g < end[tiles - 1]. A binary search: 5 steps
// for 32 tiles (one thread per particle), 3 for 8 (four).
TUMBLER_HD PoolEntry pool_entry(const int* end, int tiles, int g) {
  int lo = 0, hi = tiles - 1;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (end[mid] > g) {
      hi = mid;
    } else {
      lo = mid + 1;
    }
  }
  return {lo, g - (lo > 0 ? end[lo - 1] : 0)};
}

}  // namespace engine::cuda
