// The build without MPI (TUMBLER_MPI=OFF, or no MPI library at configure time): the CLI
// refuses an MPI launch before it would make a Session (app/study_commands.cpp), so these
// are never reached; they throw rather than pretend to be a world of one.
#include <stdexcept>

#include "study/mpi_task_farm.hpp"

namespace study::mpi {

namespace {
[[noreturn]] void no_mpi() { throw std::logic_error("this tumbler was built without MPI"); }
}  // namespace

struct Session::Impl {};

bool built_with_mpi() { return false; }

Session::Session() { no_mpi(); }
Session::~Session() = default;
std::vector<std::string> Session::gather(const std::string&) const { no_mpi(); }
bool Session::broadcast(bool) const { no_mpi(); }

MpiTaskFarm::MpiTaskFarm(const Session& session, int, std::function<void()>)
    : session_(session), rank_(0), slots_(1) {
  no_mpi();
}

void MpiTaskFarm::run(int, const FarmTask&, const FarmDone&) { no_mpi(); }

}  // namespace study::mpi
