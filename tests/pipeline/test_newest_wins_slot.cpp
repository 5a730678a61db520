#include <ego3dpose/pipeline/newest_wins_slot.hpp>

#include <future>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace ego3dpose::pipeline {
namespace {

using namespace std::chrono_literals;

// A move-only item that reports its destruction, like a frame lease returning its buffer.
struct Lease {
  int value = 0;
  std::shared_ptr<std::atomic<int>> released;
  Lease(int v, std::shared_ptr<std::atomic<int>> r) : value(v), released(std::move(r)) {}
  Lease(Lease&& o) noexcept : value(o.value), released(std::move(o.released)) {}
  Lease& operator=(Lease&& o) noexcept {
    release();
    value = o.value;
    released = std::move(o.released);
    return *this;
  }
  ~Lease() { release(); }
  void release() {
    if (released) ++*released;
    released.reset();
  }
};

TEST(NewestWinsSlot, ConsumerGetsTheNewestAndStaleItemsAreReleasedAndCounted) {
  NewestWinsSlot<Lease> slot;
  auto released = std::make_shared<std::atomic<int>>(0);
  EXPECT_FALSE(slot.put(Lease(1, released)));
  EXPECT_TRUE(slot.put(Lease(2, released)));  // 1 was never taken
  EXPECT_EQ(released->load(), 1);             // ... and its lease went back at once
  EXPECT_TRUE(slot.put(Lease(3, released)));
  auto item = slot.take(0ms);
  ASSERT_TRUE(item);
  EXPECT_EQ(item->value, 3);
  EXPECT_EQ(slot.dropped(), 2u);
  EXPECT_EQ(slot.published(), 3u);
  EXPECT_FALSE(slot.take(1ms));  // nothing new
  item.reset();
  EXPECT_EQ(released->load(), 3);
}

TEST(NewestWinsSlot, TakeWaitsForAPutAndCloseEndsTheStream) {
  NewestWinsSlot<int> slot;
  auto consumer = std::async(std::launch::async, [&] {
    std::vector<int> got;
    while (auto v = slot.take(5s)) got.push_back(*v);
    return got;
  });
  slot.put(7);
  slot.close();  // an item put before close() is still delivered
  const auto got = consumer.get();
  EXPECT_EQ(got, std::vector<int>{7});
}

TEST(NewestWinsSlot, TimesOutWhenNothingComes) {
  NewestWinsSlot<int> slot;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(slot.take(20ms));
  EXPECT_GE(std::chrono::steady_clock::now() - start, 20ms);
}

TEST(NewestWinsSlot, ConcurrentProducerNeverBlocksAndOrderIsPreserved) {
  NewestWinsSlot<uint64_t> slot;
  constexpr uint64_t kItems = 200000;
  auto consumer = std::async(std::launch::async, [&] {
    uint64_t last = 0, received = 0;
    bool in_order = true;
    for (;;) {
      // A timeout is not the end (a loaded or instrumented machine may stall the producer);
      // only close() is.
      auto v = slot.take(5s);
      if (!v) {
        if (slot.closed()) break;
        continue;
      }
      in_order = in_order && *v > last;
      last = *v;
      ++received;
    }
    return std::make_tuple(in_order, last, received);
  });
  for (uint64_t i = 1; i <= kItems; ++i) slot.put(i);
  slot.close();
  const auto [in_order, last, received] = consumer.get();
  EXPECT_TRUE(in_order);        // newest wins, but never goes back in time
  EXPECT_EQ(last, kItems);      // the final item is always delivered
  EXPECT_EQ(received + slot.dropped(), kItems);
}

}  // namespace
}  // namespace ego3dpose::pipeline
