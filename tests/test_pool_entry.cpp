// The pooled contact evaluation's bookkeeping (engine/cuda/pool_entry.hpp), the function
// the CUDA kernel runs, checked on the host against a direct enumeration: the warp's rounds
// of 32 lanes evaluate every queue entry of every tile exactly once, and each tile's
// owner, reading back the lanes of each round that hold its entries, meets its entries in
// queue order 0, 1, 2, ... (the order that makes the sums those of the per-tile path).
#include <gtest/gtest.h>

#include <random>
#include <utility>
#include <vector>

#include "engine/cuda/pool_entry.hpp"

using engine::cuda::pool_entry;
using engine::cuda::PoolEntry;

namespace {

// One warp of `tiles` tiles with these task counts, run as the kernel runs it.
void expect_every_entry_once_in_order(const std::vector<int>& tasks) {
  const int tiles = static_cast<int>(tasks.size());
  std::vector<int> end(tasks.size());
  int running = 0;
  for (int t = 0; t < tiles; ++t) end[t] = running += tasks[t];
  const int total = running;
  std::vector<std::vector<int>> seen(tasks.size());  // per tile, the places in reading order
  for (int base = 0; base < total; base += 32) {
    // The lanes of this round: lane q evaluates entry base + q.
    std::vector<PoolEntry> lane(32, PoolEntry{-1, -1});
    for (int q = 0; q < 32 && base + q < total; ++q) lane[q] = pool_entry(end.data(), tiles, base + q);
    // Each owner reads the lanes of its entries in this round, in order.
    for (int t = 0; t < tiles; ++t) {
      const int begin = end[t] - tasks[t];
      const int from = begin > base ? begin : base, to = end[t] < base + 32 ? end[t] : base + 32;
      for (int g = from; g < to; ++g) {
        ASSERT_EQ(lane[g - base].tile, t) << "entry " << g << " evaluated for another tile";
        seen[t].push_back(lane[g - base].place);
      }
    }
  }
  for (int t = 0; t < tiles; ++t) {
    ASSERT_EQ(static_cast<int>(seen[t].size()), tasks[t]) << "tile " << t;
    for (int p = 0; p < tasks[t]; ++p) EXPECT_EQ(seen[t][p], p) << "tile " << t;
  }
}

}  // namespace

TEST(PoolEntry, EveryEntryOnceAndInQueueOrder) {
  // 8 tiles (4 threads per particle) and 32 (one), empty tiles anywhere, rounds that
  // split a tile's queue, and queues longer than a round.
  expect_every_entry_once_in_order({3, 0, 5, 1, 0, 0, 7, 2});
  expect_every_entry_once_in_order({0, 0, 0, 0, 0, 0, 0, 9});
  expect_every_entry_once_in_order({55, 0, 0, 0, 0, 0, 0, 40});
  expect_every_entry_once_in_order(std::vector<int>(32, 1));
  std::mt19937 rng(7);
  for (const int tiles : {8, 32}) {
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<int> tasks(static_cast<std::size_t>(tiles));
      std::uniform_int_distribution<int> count(0, trial % 2 ? 55 : 8);
      for (int& c : tasks) c = rng() % 4 == 0 ? 0 : count(rng);
      expect_every_entry_once_in_order(tasks);
    }
  }
}

TEST(PoolEntry, FirstTileWhoseEndExceedsTheEntry) {
  const int end[] = {0, 2, 2, 5};  // tile 0 empty, tile 1 entries 0-1, tile 2 empty, tile 3 entries 2-4
  const std::pair<int, int> expected[] = {{1, 0}, {1, 1}, {3, 0}, {3, 1}, {3, 2}};
  for (int g = 0; g < 5; ++g) {
    const PoolEntry e = pool_entry(end, 4, g);
    EXPECT_EQ(e.tile, expected[g].first) << g;
    EXPECT_EQ(e.place, expected[g].second) << g;
  }
}
