// study::mpi::launch_from_environment: built with or without MPI, so that a build without
// MPI can still tell that mpirun started it (and say so instead of running the whole
// study K times over).
#include <cstdlib>
#include <string>

#include "study/mpi_task_farm.hpp"

namespace study::mpi {

namespace {

// The variable as a positive integer, or -1 when unset or not a number.
int env_int(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return -1;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return (*end == '\0' && n >= 0 && n < 1 << 30) ? static_cast<int>(n) : -1;
}

}  // namespace

Launch launch_from_environment() {
  Launch l;
  const struct {
    const char* size;
    const char* rank;
  } sources[] = {{"OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK"},
                 {"PMI_SIZE", "PMI_RANK"},
                 {"SLURM_STEP_NUM_TASKS", "PMIX_RANK"}};
  for (const auto& s : sources) {
    const bool pmix = std::string(s.rank) == "PMIX_RANK";
    // SLURM_STEP_NUM_TASKS alone means an srun step, not necessarily an MPI one.
    if (pmix ? std::getenv("PMIX_RANK") == nullptr : std::getenv(s.size) == nullptr) continue;
    l.under_launcher = true;
    const int size = env_int(s.size), rank = env_int(s.rank);
    l.size = size > 0 ? size : 1;
    l.rank = rank >= 0 ? rank : 0;
    return l;
  }
  return l;
}

}  // namespace study::mpi
