// The CUDA backend's choice of threads per particle (engine/cuda_execution.hpp), which
// needs no device: the particles of every concurrent scene count together, an explicit
// choice is kept, and the choice is always one a step kernel is compiled for; and the
// backend a name selects on this machine.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "engine/backends.hpp"
#include "engine/cuda_execution.hpp"

using engine::CudaExecution;
using engine::StepPath;
using engine::resolved_step_path;
using engine::step_path_from_name;

TEST(CudaExecution, ThreadsPerParticleFollowTheParticlesOnTheCard) {
  CudaExecution one;
  EXPECT_EQ(threads_per_particle(one, 1754, false), 4);     // the 1/8-size base case
  EXPECT_EQ(threads_per_particle(one, 14030, false), 4);    // the base case alone
  EXPECT_EQ(threads_per_particle(one, 56120, false), 2);
  EXPECT_EQ(threads_per_particle(one, 98210, false), 1);    // pooled by default
  EXPECT_EQ(threads_per_particle(one, 996130, false), 1);
  CudaExecution shared;
  shared.concurrent_scenes = 4;                       // 56,120 on the card
  EXPECT_EQ(threads_per_particle(shared, 14030, false), 2);
  shared.concurrent_scenes = 16;                      // 224,480: pooled at one lane
  EXPECT_EQ(threads_per_particle(shared, 14030, false), 1);
  shared.concurrent_scenes = 0;                       // not set: one scene
  EXPECT_EQ(threads_per_particle(shared, 14030, false), 4);
  // The boundaries, from either side.
  EXPECT_EQ(threads_per_particle(one, 30000, false), 4);
  EXPECT_EQ(threads_per_particle(one, 30001, false), 2);
  EXPECT_EQ(threads_per_particle(one, 70000, false), 2);
  EXPECT_EQ(threads_per_particle(one, 70001, false), 1);
  // Where nothing pools (float forces, --no-pooled), 2 lanes up to 5e5.
  CudaExecution unpooled;
  unpooled.pooling = engine::Pooling::Off;
  for (const bool float_forces : {false, true}) {
    const CudaExecution& e = float_forces ? one : unpooled;
    EXPECT_EQ(threads_per_particle(e, 98210, float_forces), 2) << float_forces;
    EXPECT_EQ(threads_per_particle(e, 500000, float_forces), 2) << float_forces;
    EXPECT_EQ(threads_per_particle(e, 500001, float_forces), 1) << float_forces;
  }
}

TEST(CudaExecution, AnExplicitChoiceIsKeptAndEveryDefaultIsCompiled) {
  CudaExecution e;
  e.threads_per_particle = 8;
  e.concurrent_scenes = 32;
  EXPECT_EQ(threads_per_particle(e, 14030, false), 8);
  // The pooled kernel and the 6 and 8 blocks/SM budgets exist for 1 and 4 lanes only.
  for (const long long n : {1754LL, 14030LL, 98210LL, 996130LL}) {
    for (const int k : {1, 4, 16, 64}) {
      for (const int variant : {0, 1, 2, 3}) {
        CudaExecution c;
        c.concurrent_scenes = k;
        c.pooling = variant == 1 ? engine::Pooling::On : engine::Pooling::Auto;
        c.blocks_per_sm = variant == 2 ? 6 : variant == 3 ? 8 : 0;
        const int lanes = threads_per_particle(c, n, false);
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
  EXPECT_EQ(resolved_step_path(e, 70000, false), StepPath::Persistent);
  EXPECT_EQ(resolved_step_path(e, 70001, false), StepPath::Graph);  // pooled by default
  CudaExecution unpooled = e;
  unpooled.pooling = engine::Pooling::Off;  // per particle: persistent up to 2e5
  EXPECT_EQ(resolved_step_path(unpooled, 200000, false), StepPath::Persistent);
  EXPECT_EQ(resolved_step_path(unpooled, 200001, false), StepPath::Graph);
  EXPECT_EQ(resolved_step_path(e, 200000, true), StepPath::Graph);  // float forces: no persistent kernel
  EXPECT_EQ(resolved_step_path(e, 14030, true), StepPath::Graph);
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
// thread per particle with more than 7e4 particles on the card, and never where no pooled
// kernel is compiled (the persistent path, float forces, 6 or 8 blocks/SM); On and Off are
// kept. Where it pools, the default lanes and path are the ones it runs on (1, graph).
TEST(CudaExecution, TheDefaultPoolsOneLaneAboveSeventyThousandParticlesOnTheCard) {
  using engine::Pooling;
  using engine::resolved_pooled;
  CudaExecution e;
  EXPECT_EQ(e.pooling, Pooling::Auto);
  EXPECT_FALSE(resolved_pooled(e, 14030, false));  // the base case alone: 4 lanes, persistent
  EXPECT_FALSE(resolved_pooled(e, 70000, false));  // the boundary, from below
  EXPECT_TRUE(resolved_pooled(e, 70001, false));
  EXPECT_TRUE(resolved_pooled(e, 98210, false));
  EXPECT_TRUE(resolved_pooled(e, 996130, false));
  EXPECT_FALSE(resolved_pooled(e, 996130, true));  // float forces: no pooled kernel
  for (const long long n : {70001LL, 98210LL, 996130LL}) {
    EXPECT_EQ(threads_per_particle(e, n, false), 1) << n;
    EXPECT_EQ(resolved_step_path(e, n, false), StepPath::Graph) << n;
  }
  CudaExecution shared = e;
  shared.concurrent_scenes = 4;  // 56,120 on the card: 2 lanes, per particle
  EXPECT_FALSE(resolved_pooled(shared, 14030, false));
  shared.concurrent_scenes = 5;  // 70,150: pooled, one lane each
  EXPECT_TRUE(resolved_pooled(shared, 14030, false));
  shared.concurrent_scenes = 16;
  EXPECT_TRUE(resolved_pooled(shared, 14030, false));
  CudaExecution four = e;
  four.threads_per_particle = 4;  // an explicit 4 lanes stays per particle
  EXPECT_FALSE(resolved_pooled(four, 996130, false));
  CudaExecution one = e;
  one.threads_per_particle = 1;  // an explicit 1 lane above the boundary pools
  EXPECT_TRUE(resolved_pooled(one, 98210, false));
  EXPECT_FALSE(resolved_pooled(one, 14030, false));  // but not with 7e4 particles or fewer
  for (const int b : {6, 8}) {
    CudaExecution budget = e;
    budget.blocks_per_sm = b;
    EXPECT_FALSE(resolved_pooled(budget, 996130, false)) << b;
  }
  CudaExecution persistent = e;
  persistent.path = StepPath::Persistent;  // an explicit persistent path: its kernel, per particle
  EXPECT_FALSE(resolved_pooled(persistent, 98210, false));
  EXPECT_EQ(threads_per_particle(persistent, 98210, false), 2);
  CudaExecution plain = e;
  plain.path = StepPath::Plain;  // the plain path has the pooled kernel too
  EXPECT_TRUE(resolved_pooled(plain, 98210, false));
  CudaExecution off = e;
  off.pooling = Pooling::Off;
  EXPECT_FALSE(resolved_pooled(off, 996130, false));
  CudaExecution on = e;
  on.pooling = Pooling::On;
  EXPECT_TRUE(resolved_pooled(on, 14030, false));
  // Every default the rule makes is a combination that exists.
  for (const long long n : {14030LL, 70001LL, 98210LL, 996130LL}) {
    for (const int k : {1, 4, 5, 16, 64}) {
      CudaExecution c;
      c.concurrent_scenes = k;
      CudaExecution resolved = c;
      resolved.threads_per_particle = threads_per_particle(c, n, false);
      resolved.path = resolved_step_path(c, n, false);
      resolved.pooling = resolved_pooled(c, n, false) ? Pooling::On : Pooling::Off;
      EXPECT_NO_THROW(check_cuda_execution(resolved)) << n << " particles, " << k << " scenes";
    }
  }
}

// The backend a name selects, on this machine (engine::backend_from_name): "cuda" where
// no device can run it is refused, never a silent fall-back to the CPU; "auto" is CUDA
// exactly where a device can run it; anything else is not a backend.
TEST(BackendChoice, ANameSelectsWhatThisMachineCanRunAndNothingElse) {
  std::string why;
  const bool cuda = engine::cuda_backend_available(&why);
  EXPECT_EQ(engine::backend_from_name("cpu"), engine::Backend::Cpu);
  EXPECT_EQ(engine::backend_from_name("auto"), cuda ? engine::Backend::Cuda : engine::Backend::Cpu);
  if (cuda) {
    EXPECT_EQ(engine::backend_from_name("cuda"), engine::Backend::Cuda);
  } else {
    EXPECT_FALSE(why.empty());
    try {
      engine::backend_from_name("cuda");
      ADD_FAILURE() << "backend cuda accepted without a device";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  }
  for (const char* bad : {"gpu", "CPU", "", "cuda "}) {
    EXPECT_THROW(engine::backend_from_name(bad), std::invalid_argument) << bad;
  }
}
