#pragma once
// The capture → inference hand-off: a single-producer/single-consumer slot where the newest item
// wins (a lock-free triple buffer). The producer never blocks; an item the consumer has not taken
// yet is replaced, destroyed at once (so a frame lease returns its buffer to the pool) and
// counted as dropped. The consumer holds at most the one item it is working on. End of stream is
// explicit: close() wakes the consumer, and take() returns nullopt once the slot is empty.
//
// Thread contract: put() from one producer thread, take() from one consumer thread; close(),
// dropped() and published() from any thread. No allocation after construction.

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <optional>
#include <utility>

#include <semaphore.h>

namespace ego3dpose::pipeline {

template <typename T>
class NewestWinsSlot {
 public:
  NewestWinsSlot() { ::sem_init(&wake_, 0, 0); }
  ~NewestWinsSlot() { ::sem_destroy(&wake_); }
  NewestWinsSlot(const NewestWinsSlot&) = delete;
  NewestWinsSlot& operator=(const NewestWinsSlot&) = delete;

  // Producer: hands over an item. Returns true if it replaced one the consumer never saw.
  bool put(T item) {
    buffers_[back_] = std::move(item);
    const uint8_t previous = middle_.exchange(static_cast<uint8_t>(back_ | kFresh));
    back_ = previous & kIndexMask;
    const bool replaced = (previous & kFresh) != 0;
    if (replaced) {
      buffers_[back_].reset();  // release the stale item now, not at the next put
      dropped_.fetch_add(1, std::memory_order_relaxed);
    }
    published_.fetch_add(1, std::memory_order_relaxed);
    if (waiting_.exchange(false)) ::sem_post(&wake_);
    return replaced;
  }

  // Consumer: the newest item, waiting up to `timeout`. nullopt on timeout, or when closed and
  // nothing is left.
  std::optional<T> take(std::chrono::nanoseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (auto item = try_take()) return item;
      // Closed: look once more, since the producer's last put() may have landed between the
      // look above and the close (it happens before the close, so this look sees it).
      if (closed_.load()) return try_take();
      waiting_.store(true);
      // Re-check after announcing the wait: a put() in between has either seen `waiting_` (and
      // posts) or published before our check (and we find it here).
      if (auto item = try_take()) {
        waiting_.store(false);
        return item;
      }
      if (closed_.load()) {
        waiting_.store(false);
        return try_take();
      }
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) {
        waiting_.store(false);
        return try_take();
      }
      wait_until(deadline);
    }
  }

  std::optional<T> try_take() {
    if ((middle_.load() & kFresh) == 0) return std::nullopt;
    const uint8_t previous = middle_.exchange(static_cast<uint8_t>(front_));
    front_ = previous & kIndexMask;
    std::optional<T> out = std::move(buffers_[front_]);
    buffers_[front_].reset();
    return out;
  }

  void close() {
    closed_.store(true);
    ::sem_post(&wake_);
  }
  bool closed() const { return closed_.load(); }

  // Items replaced before the consumer took them, and items put in total.
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  uint64_t published() const { return published_.load(std::memory_order_relaxed); }

 private:
  static constexpr uint8_t kIndexMask = 0x3;
  static constexpr uint8_t kFresh = 0x4;

  void wait_until(std::chrono::steady_clock::time_point deadline) {
    // steady_clock is CLOCK_MONOTONIC on Linux; sem_clockwait takes an absolute time on it.
    const auto ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(deadline.time_since_epoch()).count();
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(ns / 1000000000);
    ts.tv_nsec = static_cast<long>(ns % 1000000000);
    while (::sem_clockwait(&wake_, CLOCK_MONOTONIC, &ts) != 0 && errno == EINTR) {
    }
  }

  std::optional<T> buffers_[3];
  std::atomic<uint8_t> middle_{1};  // index of the shared buffer, | kFresh when unread
  uint8_t back_ = 0;                // producer's buffer
  uint8_t front_ = 2;               // consumer's buffer
  std::atomic<bool> waiting_{false};
  std::atomic<bool> closed_{false};
  std::atomic<uint64_t> dropped_{0};
  std::atomic<uint64_t> published_{0};
  sem_t wake_;
};

}  // namespace ego3dpose::pipeline
