// The CUDA backend's choice of threads per particle (engine/cuda_execution.hpp), which
// needs no device: the particles of every concurrent scene count together, an explicit
// choice is kept, and the choice is always one a step kernel is compiled for.
#include <gtest/gtest.h>

#include "engine/cuda_execution.hpp"

using engine::CudaExecution;
using engine::StepPath;
using engine::resolved_step_path;
using engine::step_path_from_name;

TEST(CudaExecution, ThreadsPerParticleFollowTheParticlesOnTheCard) {
  CudaExecution one;
  EXPECT_EQ(threads_per_particle(one, 1754), 4);     // the 1/8-size base case
  EXPECT_EQ(threads_per_particle(one, 14030), 4);    // the base case alone
  EXPECT_EQ(threads_per_particle(one, 98210), 2);
  EXPECT_EQ(threads_per_particle(one, 996130), 1);
  CudaExecution shared;
  shared.concurrent_scenes = 16;                      // 16 base cases: 224,480 on the card
  EXPECT_EQ(threads_per_particle(shared, 14030), 2);
  shared.concurrent_scenes = 64;                      // 897,920 on the card
  EXPECT_EQ(threads_per_particle(shared, 14030), 1);
  shared.concurrent_scenes = 0;                       // not set: one scene
  EXPECT_EQ(threads_per_particle(shared, 14030), 4);
  // The boundaries, from either side.
  EXPECT_EQ(threads_per_particle(one, 30000), 4);
  EXPECT_EQ(threads_per_particle(one, 30001), 2);
  EXPECT_EQ(threads_per_particle(one, 500000), 2);
  EXPECT_EQ(threads_per_particle(one, 500001), 1);
}

TEST(CudaExecution, AnExplicitChoiceIsKeptAndEveryDefaultIsCompiled) {
  CudaExecution e;
  e.threads_per_particle = 8;
  e.concurrent_scenes = 32;
  EXPECT_EQ(threads_per_particle(e, 14030), 8);
  // The pooled kernel and the 6 and 8 blocks/SM budgets exist for 1 and 4 lanes only.
  for (const long long n : {1754LL, 14030LL, 98210LL, 996130LL}) {
    for (const int k : {1, 4, 16, 64}) {
      for (const int variant : {0, 1, 2, 3}) {
        CudaExecution c;
        c.concurrent_scenes = k;
        c.pooling = variant == 1 ? engine::Pooling::On : engine::Pooling::Auto;
        c.blocks_per_sm = variant == 2 ? 6 : variant == 3 ? 8 : 0;
        const int lanes = threads_per_particle(c, n);
        c.threads_per_particle = lanes;
        EXPECT_NO_THROW(check_cuda_execution(c)) << n << " particles, " << k << " scenes, variant " << variant;
        if (variant != 0) {
          EXPECT_TRUE(lanes == 1 || lanes == 4) << lanes;
        }
      }
    }
  }
}

// The default step path: the persistent kernel for a scene alone on the card up to 2e5
// particles, the graph for concurrent scenes (cooperative launches serialise), large
// scenes, and where no persistent kernel is compiled (float forces, pooled, 6 or 8
// blocks/SM); an explicit path is kept. Every default is a combination that exists.
TEST(CudaExecution, TheDefaultPathIsPersistentOnlyForOneSmallSceneWithAKernel) {
  CudaExecution e;
  EXPECT_EQ(e.path, StepPath::Auto);
  EXPECT_EQ(resolved_step_path(e, 14030, false), StepPath::Persistent);
  EXPECT_EQ(resolved_step_path(e, 200000, false), StepPath::Persistent);
  EXPECT_EQ(resolved_step_path(e, 200001, false), StepPath::Graph);
  EXPECT_EQ(resolved_step_path(e, 14030, true), StepPath::Graph);  // float forces
  CudaExecution shared = e;
  shared.concurrent_scenes = 2;
  EXPECT_EQ(resolved_step_path(shared, 14030, false), StepPath::Graph);
  CudaExecution pooled = e;
  pooled.pooling = engine::Pooling::On;
  EXPECT_EQ(resolved_step_path(pooled, 14030, false), StepPath::Graph);
  for (const int b : {0, 4, 6, 8}) {
    CudaExecution budget = e;
    budget.blocks_per_sm = b;
    const StepPath p = resolved_step_path(budget, 14030, false);
    EXPECT_EQ(p, b == 6 || b == 8 ? StepPath::Graph : StepPath::Persistent) << b;
    budget.path = p;
    EXPECT_NO_THROW(check_cuda_execution(budget)) << b;
  }
  for (const StepPath explicit_path : {StepPath::Graph, StepPath::Plain, StepPath::Persistent}) {
    CudaExecution chosen = shared;
    chosen.path = explicit_path;
    EXPECT_EQ(resolved_step_path(chosen, 996130, false), explicit_path);
  }
  EXPECT_EQ(step_path_from_name("auto"), StepPath::Auto);
  EXPECT_STREQ(engine::to_string(StepPath::Auto), "auto");
}

// The default evaluation (Pooling::Auto): pooled only where it was measured faster, one
// thread per particle with more than 5e5 particles on the card, and never where no pooled
// kernel is compiled (the persistent path, float forces, 6 or 8 blocks/SM); On and Off are
// kept.
TEST(CudaExecution, TheDefaultPoolsOnlyOneLaneOnAFullCard) {
  using engine::Pooling;
  using engine::resolved_pooled;
  CudaExecution e;
  EXPECT_EQ(e.pooling, Pooling::Auto);
  EXPECT_FALSE(resolved_pooled(e, 14030, false));   // the base case alone: 4 lanes, persistent
  EXPECT_FALSE(resolved_pooled(e, 98210, false));   // 2 lanes
  EXPECT_FALSE(resolved_pooled(e, 500000, false));  // the boundary, from below
  EXPECT_TRUE(resolved_pooled(e, 500001, false));
  EXPECT_TRUE(resolved_pooled(e, 996130, false));
  EXPECT_FALSE(resolved_pooled(e, 996130, true));  // float forces: no pooled kernel
  CudaExecution shared = e;
  shared.concurrent_scenes = 16;  // 224,480 on the card: 2 lanes, per particle
  EXPECT_FALSE(resolved_pooled(shared, 14030, false));
  shared.concurrent_scenes = 64;  // 897,920: one lane each, pooled
  EXPECT_TRUE(resolved_pooled(shared, 14030, false));
  CudaExecution four = e;
  four.threads_per_particle = 4;  // an explicit 4 lanes stays per particle
  EXPECT_FALSE(resolved_pooled(four, 996130, false));
  CudaExecution one = e;
  one.threads_per_particle = 1;  // an explicit 1 lane on a full card pools
  EXPECT_TRUE(resolved_pooled(one, 996130, false));
  EXPECT_FALSE(resolved_pooled(one, 14030, false));  // but not with 5e5 particles or fewer
  for (const int b : {6, 8}) {
    CudaExecution budget = e;
    budget.blocks_per_sm = b;
    EXPECT_FALSE(resolved_pooled(budget, 996130, false)) << b;
  }
  CudaExecution persistent = e;
  persistent.path = StepPath::Persistent;
  EXPECT_FALSE(resolved_pooled(persistent, 996130, false));
  CudaExecution off = e;
  off.pooling = Pooling::Off;
  EXPECT_FALSE(resolved_pooled(off, 996130, false));
  CudaExecution on = e;
  on.pooling = Pooling::On;
  EXPECT_TRUE(resolved_pooled(on, 14030, false));
}
