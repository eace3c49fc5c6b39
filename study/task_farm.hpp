#pragma once
// study::TaskFarm: the seam between the study drivers and whatever spreads their work over
// processes (MPI: study/mpi_task_farm.hpp). A farm runs the tasks 0 .. count-1, each
// exactly once, on its workers, and hands every task's result (a string the task chose)
// back to one manager. The drivers on top of it (study/farm_drivers.hpp) know nothing of
// MPI; the MPI farm knows nothing of studies.
//
// Every process of the farm calls run() with the same count and the same task; the task
// runs wherever runs_tasks() is true, done() only where is_manager() is true (the MPI
// farm: rank 0 manages and runs nothing, ranks 1.. run tasks; an in-process farm, as the
// tests use, does both).
#include <functional>
#include <string>

namespace study {

// Runs on a worker; returns the payload for the manager.
using FarmTask = std::function<std::string(int index)>;
// Runs on the manager, one call at a time, in completion order; worker names who ran it.
using FarmDone = std::function<void(int index, int worker, const std::string& payload)>;

class TaskFarm {
 public:
  virtual ~TaskFarm() = default;
  virtual bool is_manager() const = 0;
  virtual bool runs_tasks() const = 0;

  // Returns when every task has been run and reported (manager) or when the manager has
  // no more work (worker). A task that throws, or a done() that throws, stops the farm:
  // no further task is handed out, the ones in flight finish (their results are in the
  // cache; done() is not called for them), and the manager's run() then throws (done's
  // own exception, or std::runtime_error naming the worker, the task and what() of the
  // task's exception). Workers return normally; the manager carries the error.
  virtual void run(int count, const FarmTask& task, const FarmDone& done) = 0;
};

}  // namespace study
