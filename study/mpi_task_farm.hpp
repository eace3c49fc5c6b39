#pragma once
// MPI for the study drivers (`mpirun -n K tumbler sweep|sample|optimise STUDY.json`).
//
// Choices (the README's "Running on several GPUs or nodes" says the same for users):
// - Manager/worker: rank 0 is a pure manager. It hands out task indices one at a time,
//   the next free index to whichever worker asks first (dynamic: a slow point never
//   holds up the points behind it), and gathers results; it runs no simulation, so its
//   bookkeeping never competes with a point and the outcome does not depend on timing.
//   K ranks therefore give K - 1 workers (one per GPU: mpirun -n GPUs+1).
// - Only the thread that made the Session calls MPI (MPI_THREAD_FUNNELED). A worker runs
//   each task on a thread of its own (up to slots_per_worker at once, `--concurrent`)
//   and talks to the manager from its main thread.
// - Every wait is a probe-and-sleep loop (MPI_Iprobe / MPI_Test, sleeping up to 2 ms),
//   never a blocking MPI call: Open MPI's blocking calls spin a core at 100 %, which on a
//   small node would take a core from the simulations (the manager waits for hours).
//   Tasks take seconds to hours, so a millisecond of latency costs nothing.
// - A rank that dies aborts the job (Open MPI's default); everything a worker finished is
//   already in the point cache, so running the command again completes the study, and
//   rank 0 writes no table before it has every result.
// - Without MPI at build time (TUMBLER_MPI=OFF or no MPI found) this header still
//   compiles: built_with_mpi() is false and Session / MpiTaskFarm throw std::logic_error
//   (study/mpi_task_farm_none.cpp); the CLI refuses an MPI launch before it gets here.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "study/task_farm.hpp"

namespace study::mpi {

bool built_with_mpi();

// What the launcher says through the environment, read without initialising MPI (an MPI
// library is not needed to read it, and MPI_Init outside a launcher costs a start-up):
// Open MPI's mpirun sets OMPI_COMM_WORLD_SIZE/RANK, MPICH's and Slurm's PMI-2 PMI_SIZE/
// PMI_RANK; under Slurm's PMIx (srun --mpi=pmix) only PMIX_RANK tells, with the size
// in SLURM_STEP_NUM_TASKS.
struct Launch {
  bool under_launcher = false;  // one of those variables is set
  int size = 1;                 // the world size they give (1 when they do not say)
  int rank = 0;                 // this process's rank (0 when they do not say)
};
Launch launch_from_environment();

struct World {
  int rank = 0;
  int size = 1;
  int local_rank = 0;  // rank among the ranks of this node (selects the GPU)
  std::string host;
};

// MPI for the lifetime of one distributed command: MPI_Init_thread in the constructor; in
// the destructor a barrier (so workers wait, asleep, while rank 0 writes the report) and
// MPI_Finalize. One per process; make it on the thread that will call MPI.
class Session {
 public:
  Session();
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const World& world() const { return world_; }

  // Rank 0 receives every rank's string, indexed by rank; the other ranks get {}.
  std::vector<std::string> gather(const std::string& mine) const;
  // Every rank returns rank 0's value.
  bool broadcast(bool value) const;

  struct Impl;
  Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
  World world_;
};

// The TaskFarm over a Session (see the file comment). setup_thread runs first on every
// task's thread: the OpenMP thread count and the CUDA device are per-thread settings.
class MpiTaskFarm : public TaskFarm {
 public:
  MpiTaskFarm(const Session& session, int slots_per_worker, std::function<void()> setup_thread = {});
  bool is_manager() const override { return rank_ == 0; }
  bool runs_tasks() const override { return rank_ != 0; }
  void run(int count, const FarmTask& task, const FarmDone& done) override;

 private:
  const Session& session_;
  int rank_;
  int slots_;
  std::function<void()> setup_thread_;
};

}  // namespace study::mpi
