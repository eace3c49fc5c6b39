#pragma once
// An in-process study::TaskFarm for tests: the calling thread manages, `workers` threads
// take the next free index as MPI workers do, and a random delay per task makes results
// arrive out of order, so the drivers' reassembly is tested without mpirun.
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "study/task_farm.hpp"

class ThreadTaskFarm : public study::TaskFarm {
 public:
  explicit ThreadTaskFarm(int workers, unsigned seed = 1) : workers_(workers), seed_(seed) {}
  bool is_manager() const override { return true; }
  bool runs_tasks() const override { return true; }

  void run(int count, const study::FarmTask& task, const study::FarmDone& done) override {
    struct Result {
      int index, worker;
      bool ok;
      std::string body;
    };
    std::mutex m;
    std::condition_variable cv;
    std::deque<Result> results;
    int next = 0, finished_workers = 0;
    bool stop = false;
    std::vector<std::thread> threads;
    for (int w = 0; w < workers_; ++w) {
      threads.emplace_back([&, w] {
        std::mt19937 rng(seed_ + static_cast<unsigned>(w));
        for (;;) {
          int i;
          {
            std::lock_guard<std::mutex> g(m);
            if (stop || next >= count) break;
            i = next++;
          }
          std::this_thread::sleep_for(std::chrono::microseconds(rng() % 3000));
          Result r{i, w + 1, true, {}};
          try {
            r.body = task(i);
          } catch (const std::exception& e) {
            r.ok = false;
            r.body = e.what();
          }
          std::lock_guard<std::mutex> g(m);
          results.push_back(std::move(r));
          cv.notify_all();
        }
        std::lock_guard<std::mutex> g(m);
        ++finished_workers;
        cv.notify_all();
      });
    }
    std::exception_ptr error;
    for (;;) {
      std::unique_lock<std::mutex> lock(m);
      cv.wait(lock, [&] { return !results.empty() || finished_workers == workers_; });
      if (results.empty()) break;
      Result r = std::move(results.front());
      results.pop_front();
      lock.unlock();
      if (error) continue;
      try {
        if (!r.ok) throw std::runtime_error("worker " + std::to_string(r.worker) + ": " + r.body);
        done(r.index, r.worker, r.body);
      } catch (...) {
        error = std::current_exception();
        std::lock_guard<std::mutex> g(m);
        stop = true;
      }
    }
    for (std::thread& t : threads) t.join();
    if (error) std::rethrow_exception(error);
  }

 private:
  int workers_;
  unsigned seed_;
};
