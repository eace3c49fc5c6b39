// An MPI launcher (mpirun -n K, srun) starts K copies of tumbler. Only the study drivers
// share work between them; anything else would run K times over, K processes writing the
// same files. So before a verb runs: with more than one rank, a verb other than
// optimise/sweep/sample, or any verb of a build without MPI, is refused as bad input
// (exit 2), with the message printed by rank 0 alone.
#include <cstdio>
#include <string>

#include "app/commands.hpp"
#include "study/mpi_task_farm.hpp"

namespace app {

int refuse_mpi_launch(const std::string& verb) {
  const study::mpi::Launch launch = study::mpi::launch_from_environment();
  if (!launch.under_launcher || launch.size <= 1) return kExitOk;
  const bool driver = verb == "optimise" || verb == "sweep" || verb == "sample";
  std::string why;
  if (!study::mpi::built_with_mpi()) {
    why = "an MPI launcher started " + std::to_string(launch.size) +
          " ranks, but this build of tumbler has no MPI (configured with TUMBLER_MPI=OFF, or no MPI "
          "library was found: install libopenmpi-dev and rebuild); run it without mpirun, or split "
          "a sweep or sample over processes with --shard I/N";
  } else if (!driver) {
    why = "`tumbler " + verb + "` does not use MPI (only optimise, sweep and sample share their work "
          "between ranks); run it without mpirun";
  } else {
    return kExitOk;
  }
  if (launch.rank == 0) std::fprintf(stderr, "tumbler: error: %s\n", why.c_str());
  return kExitBadInput;
}

}  // namespace app
