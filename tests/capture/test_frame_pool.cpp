#include <memory>
#include <stdexcept>
#include <thread>
#include <utility>

#include <gtest/gtest.h>

#include <ego3dpose/capture/frame.hpp>

using namespace ego3dpose::capture;

TEST(FramePool, LeasesReturnTheirBufferWhenDestroyed) {
  FramePool pool(2, 8, 4, CV_8UC3);
  EXPECT_EQ(pool.available(), 2);
  {
    PoolLease a = pool.acquire();
    ASSERT_TRUE(a);
    EXPECT_EQ(a.image().cols, 8);
    EXPECT_EQ(a.image().rows, 4);
    EXPECT_EQ(pool.available(), 1);
  }
  EXPECT_EQ(pool.available(), 2);
}

TEST(FramePool, AnExhaustedPoolGivesAnEmptyLease) {
  FramePool pool(1, 8, 4, CV_8UC3);
  PoolLease a = pool.acquire();
  PoolLease b = pool.acquire();
  EXPECT_TRUE(a);
  EXPECT_FALSE(b);
  a.reset();
  EXPECT_TRUE(pool.acquire());
}

TEST(FramePool, MovingALeaseMovesTheOwnership) {
  FramePool pool(2, 8, 4, CV_8UC3);
  PoolLease a = pool.acquire();
  const uchar* data = a.image().data;
  PoolLease b = std::move(a);
  EXPECT_FALSE(a);  // NOLINT(bugprone-use-after-move): the moved-from state is the contract
  EXPECT_EQ(b.image().data, data);
  EXPECT_EQ(pool.available(), 1);
  PoolLease c = pool.acquire();
  c = std::move(b);  // c's own buffer goes back, b's is now c's
  EXPECT_EQ(pool.available(), 1);
  EXPECT_EQ(c.image().data, data);
}

TEST(FramePool, BuffersComeBackWhenAnExceptionUnwindsTheConsumer) {
  FramePool pool(3, 8, 4, CV_8UC3);
  try {
    StereoFrame frame;
    frame.leases[0] = pool.acquire();
    frame.leases[1] = pool.acquire();
    frame.left = frame.leases[0].image();
    frame.right = frame.leases[1].image();
    EXPECT_EQ(pool.available(), 1);
    throw std::runtime_error("inference failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(pool.available(), 3);
}

TEST(FramePool, TheSameBuffersAreHandedOutAgain) {
  FramePool pool(2, 8, 4, CV_8UC3);
  const uchar* first = nullptr;
  const uchar* second = nullptr;
  {
    PoolLease a = pool.acquire();
    PoolLease b = pool.acquire();
    first = a.image().data;
    second = b.image().data;
  }
  for (int i = 0; i < 10; ++i) {
    PoolLease a = pool.acquire();
    EXPECT_TRUE(a.image().data == first || a.image().data == second);
  }
}

TEST(FramePool, ALeaseCanBeReturnedFromAnotherThread) {
  FramePool pool(1, 8, 4, CV_8UC3);
  PoolLease a = pool.acquire();
  std::thread consumer([lease = std::move(a)]() mutable { lease.reset(); });
  consumer.join();
  EXPECT_EQ(pool.available(), 1);
}

TEST(FramePoolDeathTest, DestroyingAPoolWithBuffersOutIsABug) {
  EXPECT_DEATH(
      {
        auto pool = std::make_unique<FramePool>(1, 8, 4, CV_8UC3);
        PoolLease lease = pool->acquire();
        pool.reset();
      },
      "still leased");
}
