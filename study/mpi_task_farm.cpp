// The MPI task farm (built only where CMake found MPI). See mpi_task_farm.hpp for the
// choices; the protocol, on a duplicate of MPI_COMM_WORLD:
//   worker -> 0  kRequest  ""                     a slot of this worker is free
//   0 -> worker  kTask     "<index>"              run this task
//   0 -> worker  kStop     ""                     no more tasks (sent once per worker)
//   worker -> 0  kResult   "<index>\n<payload>"   the task returned payload
//   worker -> 0  kFailed   "<index>\n<what()>"    the task threw
// A worker has at most one request outstanding, so it receives exactly one kStop; the
// manager is done when every worker has had its kStop and no task is in flight.
#include <mpi.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "study/mpi_task_farm.hpp"

namespace study::mpi {

struct Session::Impl {
  MPI_Comm comm = MPI_COMM_NULL;
};

bool built_with_mpi() { return true; }

namespace {

enum Tag : int { kRequest = 1, kTask = 2, kStop = 3, kResult = 4, kFailed = 5 };

void check(int rc, const char* call) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + call + " failed");
}

// Sleeps between polls: briefly at first (the answer to a request comes at once), then
// up to 2 ms (a manager waiting on simulations, a worker waiting for rank 0's report).
class Backoff {
 public:
  void pause() {
    using std::chrono::microseconds;
    std::this_thread::sleep_for(microseconds(polls_ < 20 ? 20 : polls_ < 200 ? 200 : 2000));
    ++polls_;
  }

 private:
  int polls_ = 0;
};

struct Message {
  int source = -1;
  int tag = -1;
  std::string body;
};

Message receive(MPI_Comm comm, int source) {
  MPI_Status st;
  int flag = 0;
  Backoff backoff;
  for (;;) {
    check(MPI_Iprobe(source, MPI_ANY_TAG, comm, &flag, &st), "MPI_Iprobe");
    if (flag) break;
    backoff.pause();
  }
  int n = 0;
  check(MPI_Get_count(&st, MPI_CHAR, &n), "MPI_Get_count");
  Message m{st.MPI_SOURCE, st.MPI_TAG, std::string(static_cast<std::size_t>(n), '\0')};
  check(MPI_Recv(m.body.data(), n, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, comm, MPI_STATUS_IGNORE),
        "MPI_Recv");
  return m;
}

void send(MPI_Comm comm, int dest, int tag, const std::string& body) {
  check(MPI_Send(body.data(), static_cast<int>(body.size()), MPI_CHAR, dest, tag, comm), "MPI_Send");
}

std::string what(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
    return "unknown exception";
  }
}

// "<index>\n<rest>"
std::pair<int, std::string> split_indexed(const std::string& body) {
  const std::size_t nl = body.find('\n');
  if (nl == std::string::npos) throw std::logic_error("MPI task farm: malformed message");
  return {std::stoi(body.substr(0, nl)), body.substr(nl + 1)};
}

}  // namespace

Session::Session() : impl_(std::make_unique<Impl>()) {
  int provided = 0;
  check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  if (provided < MPI_THREAD_FUNNELED) {
    MPI_Finalize();
    throw std::runtime_error("MPI: this MPI library cannot host threads (MPI_THREAD_FUNNELED)");
  }
  check(MPI_Comm_dup(MPI_COMM_WORLD, &impl_->comm), "MPI_Comm_dup");
  check(MPI_Comm_rank(impl_->comm, &world_.rank), "MPI_Comm_rank");
  check(MPI_Comm_size(impl_->comm, &world_.size), "MPI_Comm_size");
  // The local rank as Open MPI's mpirun numbers it; elsewhere (srun, MPICH) the rank within
  // the node's shared-memory communicator, which numbers the node's ranks the same way.
  if (const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_RANK")) {
    world_.local_rank = std::atoi(local);
  } else {
    MPI_Comm node;
    check(MPI_Comm_split_type(impl_->comm, MPI_COMM_TYPE_SHARED, world_.rank, MPI_INFO_NULL, &node),
          "MPI_Comm_split_type");
    check(MPI_Comm_rank(node, &world_.local_rank), "MPI_Comm_rank");
    MPI_Comm_free(&node);
  }
  char host[MPI_MAX_PROCESSOR_NAME];
  int len = 0;
  check(MPI_Get_processor_name(host, &len), "MPI_Get_processor_name");
  world_.host.assign(host, static_cast<std::size_t>(len));
}

Session::~Session() {
  // A polled barrier: the workers sleep here while rank 0 writes the report and plots.
  MPI_Request request;
  if (MPI_Ibarrier(impl_->comm, &request) == MPI_SUCCESS) {
    int flag = 0;
    Backoff backoff;
    while (MPI_Test(&request, &flag, MPI_STATUS_IGNORE) == MPI_SUCCESS && !flag) backoff.pause();
  }
  MPI_Comm_free(&impl_->comm);
  MPI_Finalize();
}

std::vector<std::string> Session::gather(const std::string& mine) const {
  const int n = static_cast<int>(mine.size());
  std::vector<int> counts(world_.rank == 0 ? world_.size : 0), displs(counts.size());
  check(MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, impl_->comm), "MPI_Gather");
  int total = 0;
  for (std::size_t r = 0; r < counts.size(); ++r) {
    displs[r] = total;
    total += counts[r];
  }
  std::string all(static_cast<std::size_t>(total), '\0');
  check(MPI_Gatherv(mine.data(), n, MPI_CHAR, all.data(), counts.data(), displs.data(), MPI_CHAR, 0,
                    impl_->comm),
        "MPI_Gatherv");
  std::vector<std::string> out;
  for (std::size_t r = 0; r < counts.size(); ++r) out.push_back(all.substr(displs[r], counts[r]));
  return out;
}

bool Session::broadcast(bool value) const {
  int v = value ? 1 : 0;
  check(MPI_Bcast(&v, 1, MPI_INT, 0, impl_->comm), "MPI_Bcast");
  return v != 0;
}

MpiTaskFarm::MpiTaskFarm(const Session& session, int slots_per_worker, std::function<void()> setup_thread)
    : session_(session),
      rank_(session.world().rank),
      slots_(slots_per_worker < 1 ? 1 : slots_per_worker),
      setup_thread_(std::move(setup_thread)) {}

void MpiTaskFarm::run(int count, const FarmTask& task, const FarmDone& done) {
  const MPI_Comm comm = session_.impl().comm;
  if (rank_ == 0) {
    const int workers = session_.world().size - 1;
    int next = 0, in_flight = 0, stopped = 0;
    std::exception_ptr error;
    while (stopped < workers || in_flight > 0) {
      const Message m = receive(comm, MPI_ANY_SOURCE);
      if (m.tag == kRequest) {
        if (!error && next < count) {
          send(comm, m.source, kTask, std::to_string(next++));
          ++in_flight;
        } else {
          send(comm, m.source, kStop, "");
          ++stopped;
        }
      } else if (m.tag == kResult || m.tag == kFailed) {
        --in_flight;
        const auto [index, rest] = split_indexed(m.body);
        if (error) continue;  // stopping: the result is in the cache, the rerun finds it
        if (m.tag == kFailed) {
          error = std::make_exception_ptr(std::runtime_error(
              "rank " + std::to_string(m.source) + ", task " + std::to_string(index) + ": " + rest));
        } else {
          try {
            done(index, m.source, rest);
          } catch (...) {
            error = std::current_exception();
          }
        }
        // The points in flight are let finish (their results land in the cache, so the
        // rerun after the fix need not redo them); say so now, as that may take a while.
        if (error && in_flight > 0) {
          std::fprintf(stderr, "MPI: %s\nMPI: stopping: no new work; waiting for the %d task(s) in flight, "
                               "whose results stay in the cache\n", what(error).c_str(), in_flight);
        }
      } else {
        throw std::logic_error("MPI task farm: unexpected message tag " + std::to_string(m.tag));
      }
    }
    if (error) std::rethrow_exception(error);
    return;
  }

  // A worker: the main thread keeps every slot busy and reports; tasks run on threads.
  struct Finished {
    int index = -1;
    bool ok = true;
    std::string body;
  };
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<Finished> finished;
  std::map<int, std::thread> threads;
  bool stopped = false;
  for (;;) {
    while (!stopped && static_cast<int>(threads.size()) < slots_) {
      send(comm, 0, kRequest, "");
      const Message reply = receive(comm, 0);
      if (reply.tag == kStop) {
        stopped = true;
        break;
      }
      if (reply.tag != kTask) throw std::logic_error("MPI task farm: unexpected reply");
      const int index = std::stoi(reply.body);
      threads.emplace(index, std::thread([&, index] {
                        Finished f;
                        f.index = index;
                        try {
                          if (setup_thread_) setup_thread_();
                          f.body = task(index);
                        } catch (const std::exception& e) {
                          f.ok = false;
                          f.body = e.what();
                        } catch (...) {
                          f.ok = false;
                          f.body = "unknown exception";
                        }
                        std::lock_guard<std::mutex> guard(mutex);
                        finished.push_back(std::move(f));
                        cv.notify_one();
                      }));
    }
    if (threads.empty()) return;
    Finished f;
    {
      std::unique_lock<std::mutex> lock(mutex);
      cv.wait(lock, [&] { return !finished.empty(); });
      f = std::move(finished.back());
      finished.pop_back();
    }
    threads.at(f.index).join();
    threads.erase(f.index);
    send(comm, 0, f.ok ? kResult : kFailed, std::to_string(f.index) + "\n" + f.body);
  }
}

}  // namespace study::mpi
