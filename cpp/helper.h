// The improvement's helper thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace obbcage {

// A second thread for independent pieces of work (the shrink flow plans the moves of a few
// vertices side by side, `Improver::flow`; the shrink makes its baseline beside the first
// collapses, `Improver::shrink`). Between jobs the helper spins for a while (the flow hands it
// one every few tens of microseconds, far less than waking a sleeping thread takes), then
// sleeps until the next. Without a helper (`Helper(false)`), or when it is not there in
// time, the caller does all the pieces itself, in order.
class Helper {
 public:
  explicit Helper(bool start) {
    if (start) thread_ = std::thread([this] { serve(); });
  }
  ~Helper() {
    if (!thread_.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_.store(true);
    }
    wake_.notify_one();
    thread_.join();
  }
  Helper(const Helper&) = delete;
  Helper& operator=(const Helper&) = delete;

  bool running() const { return thread_.joinable(); }

  // Runs `work(i, t)` for every i < n, `t` 0 on this thread, which takes them from the first
  // up, and 1 on the helper, which takes them from the last down, at once; returns when all are
  // done (an exception from either thread is thrown here then). Two pieces of work must not
  // write anything that another reads.
  template <class Work>
  void share(std::size_t n, const Work& work) {
    if (!running()) {
      for (std::size_t i = 0; i < n; ++i) work(i, 0);
      return;
    }
    Job job;
    job.work = &work;
    job.left.store(std::uint64_t{n} << 32);
    job.run = [](const void* w, std::size_t i) { (*static_cast<const Work*>(w))(i, 1); };
    job_ = &job;
    const std::uint64_t epoch = ++epoch_ << 2;
    slot_.store(epoch | kOpen);
    if (sleeping_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      wake_.notify_one();
    }
    std::exception_ptr mine;
    try {
      for (std::size_t i; take(job, false, i);) work(i, 0);
    } catch (...) {
      mine = std::current_exception();
    }
    // Taken back if the helper has not come for it, or else waited for.
    std::uint64_t open = epoch | kOpen;
    if (!slot_.compare_exchange_strong(open, epoch | kClosed))
      while (slot_.load(std::memory_order_acquire) != (epoch | kDone)) pause();
    if (mine) std::rethrow_exception(mine);
    if (job.error) std::rethrow_exception(job.error);
  }

 private:
  struct Job {
    const void* work = nullptr;
    void (*run)(const void*, std::size_t) = nullptr;
    std::atomic<std::uint64_t> left{0};  // the pieces not taken yet: from the low half to the high
    std::exception_ptr error;            // the helper's
  };

  // Takes the first piece of `job` left (the last, `from_back`) into `i`; false if none is.
  static bool take(Job& job, bool from_back, std::size_t& i) {
    std::uint64_t left = job.left.load(std::memory_order_relaxed), taken;
    do {
      const std::uint32_t first = static_cast<std::uint32_t>(left), end = static_cast<std::uint32_t>(left >> 32);
      if (first == end) return false;
      i = from_back ? end - 1 : first;
      taken = from_back ? left - (std::uint64_t{1} << 32) : left + 1;
    } while (!job.left.compare_exchange_weak(left, taken, std::memory_order_relaxed));
    return true;
  }

  // The slot's two low bits: the job of the epoch above them is open to the helper, taken by
  // it, done by it, or taken back by the caller.
  static constexpr std::uint64_t kClosed = 0, kOpen = 1, kTaken = 2, kDone = 3;
  // How long the helper spins after a job before it sleeps.
  static constexpr std::chrono::microseconds kSpin{500};

  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#else
    std::this_thread::yield();
#endif
  }

  // The helper's loop: takes each open job once, spinning between jobs, sleeping after `kSpin`
  // without one.
  void serve() {
    std::uint64_t seen = 0;  // the last epoch looked at
    const auto fresh = [&](std::uint64_t s) { return (s & 3) == kOpen && (s >> 2) != seen; };
    auto idle_since = std::chrono::steady_clock::now();
    for (std::uint32_t spins = 0; !quit_.load(std::memory_order_relaxed); ++spins) {
      std::uint64_t s = slot_.load(std::memory_order_acquire);
      if (fresh(s)) {
        seen = s >> 2;
        const std::uint64_t epoch = s & ~std::uint64_t{3};
        if (slot_.compare_exchange_strong(s, epoch | kTaken, std::memory_order_acq_rel)) {
          try {
            for (std::size_t i; take(*job_, true, i);) job_->run(job_->work, i);
          } catch (...) {
            job_->error = std::current_exception();
          }
          slot_.store(epoch | kDone, std::memory_order_release);
        }
        idle_since = std::chrono::steady_clock::now();
        continue;
      }
      if (spins % 64 != 0 || std::chrono::steady_clock::now() - idle_since < kSpin) {
        pause();
        continue;
      }
      std::unique_lock<std::mutex> lock(mutex_);
      sleeping_.store(true);
      wake_.wait(lock, [&] { return quit_.load() || fresh(slot_.load()); });
      sleeping_.store(false);
      idle_since = std::chrono::steady_clock::now();
    }
  }

  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<bool> quit_{false};
  std::atomic<bool> sleeping_{false};
  std::atomic<std::uint64_t> slot_{kClosed};
  std::uint64_t epoch_ = 0;  // the caller's count of jobs
  Job* job_ = nullptr;       // the open job, published by `slot_`
};

}  // namespace obbcage
