// The pose pool: frames come back when their last holder lets go, on any thread, and are
// reused; it grows (never overwrites) when publishers hold every frame; frames may outlive it.
#include <memory>
#include <set>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/pipeline/pose_pool.hpp>

namespace ego3dpose::pipeline {
namespace {

TEST(PoseFramePool, AFrameComesBackWhenItsLastHolderLetsGo) {
  PoseFramePool pool(2);
  std::shared_ptr<PoseFrame> a = pool.acquire();
  a->sequence = 7;
  std::shared_ptr<const PoseFrame> publisher = a;  // a client's queue holds it too
  a.reset();
  const std::shared_ptr<PoseFrame> b = pool.acquire();
  EXPECT_NE(b.get(), publisher.get()) << "a frame a publisher holds was handed out again";
  const PoseFrame* held = publisher.get();
  publisher.reset();
  const std::shared_ptr<PoseFrame> c = pool.acquire();
  EXPECT_EQ(c.get(), held);
  EXPECT_EQ(c->sequence, 7u) << "contents are left as they were (the pipeline overwrites them)";
  EXPECT_EQ(pool.size(), 2u);
}

TEST(PoseFramePool, GrowsRatherThanOverwriteAFrameSomeoneHolds) {
  PoseFramePool pool(2);
  std::vector<std::shared_ptr<PoseFrame>> held;
  std::set<const PoseFrame*> distinct;
  for (int i = 0; i < 5; ++i) {
    held.push_back(pool.acquire());
    distinct.insert(held.back().get());
  }
  EXPECT_EQ(distinct.size(), 5u);
  EXPECT_EQ(pool.size(), 5u);
}

TEST(PoseFramePool, FramesDroppedOnOtherThreadsAndAfterThePoolAreReturnedSafely) {
  std::vector<std::shared_ptr<const PoseFrame>> outlive;
  {
    PoseFramePool pool(4);
    for (int round = 0; round < 200; ++round) {
      std::shared_ptr<PoseFrame> frame = pool.acquire();
      frame->sequence = static_cast<uint64_t>(round);
      std::shared_ptr<const PoseFrame> shared = frame;
      frame.reset();
      // Another thread reads it and drops the last reference, as the server's io thread does.
      std::thread reader([p = std::move(shared), round]() mutable {
        EXPECT_EQ(p->sequence, static_cast<uint64_t>(round));
        p.reset();
      });
      reader.join();
    }
    EXPECT_EQ(pool.size(), 4u) << "every frame came back";
    outlive.push_back(pool.acquire());
  }
  EXPECT_EQ(outlive.back()->sequence, 199u);
  outlive.clear();  // returned to a pool that is gone: its state lived on for this
}

}  // namespace
}  // namespace ego3dpose::pipeline
