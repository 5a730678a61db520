// The emulated kernel answers as videobuf2/uvcvideo would for the calls the capture code makes.
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <ego3dpose/capture/v4l2_emulator.hpp>

using namespace ego3dpose::capture;

namespace {

struct Fixture : ::testing::Test {
  Fixture() {
    emu.add_camera("/dev/video0", EmulatedCameraSpec::uvc({{640, 480}, {320, 240}}));
    fd = emu.open("/dev/video0", O_RDWR | O_NONBLOCK);
  }
  int call(unsigned long request, void* arg) {
    errno = 0;
    return emu.ioctl(fd, request, arg) == 0 ? 0 : errno;
  }
  int set_format(uint32_t fourcc, uint32_t w, uint32_t h) {
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.pixelformat = fourcc;
    f.fmt.pix.width = w;
    f.fmt.pix.height = h;
    return call(VIDIOC_S_FMT, &f);
  }
  int request(uint32_t count) {
    v4l2_requestbuffers r{};
    r.count = count;
    r.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    r.memory = V4L2_MEMORY_MMAP;
    const int e = call(VIDIOC_REQBUFS, &r);
    granted = r.count;
    return e;
  }
  int buffer_call(unsigned long req, uint32_t index, v4l2_buffer* out = nullptr) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    const int e = call(req, &b);
    if (out) *out = b;
    return e;
  }
  int stream(bool on) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    return call(on ? VIDIOC_STREAMON : VIDIOC_STREAMOFF, &type);
  }

  V4l2Emulator emu;
  int fd = -1;
  uint32_t granted = 0;
};

}  // namespace

TEST_F(Fixture, QuerycapReportsAStreamingCaptureDevice) {
  v4l2_capability cap{};
  ASSERT_EQ(call(VIDIOC_QUERYCAP, &cap), 0);
  EXPECT_STREQ(reinterpret_cast<const char*>(cap.driver), "uvcvideo");
  EXPECT_TRUE(cap.device_caps & V4L2_CAP_VIDEO_CAPTURE);
  EXPECT_TRUE(cap.device_caps & V4L2_CAP_STREAMING);
  EXPECT_TRUE(cap.capabilities & V4L2_CAP_DEVICE_CAPS);
}

TEST_F(Fixture, EnumerationsEndWithEinval) {
  v4l2_fmtdesc d{};
  d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  d.index = 0;
  ASSERT_EQ(call(VIDIOC_ENUM_FMT, &d), 0);
  EXPECT_EQ(d.pixelformat, static_cast<uint32_t>(V4L2_PIX_FMT_MJPEG));
  EXPECT_TRUE(d.flags & V4L2_FMT_FLAG_COMPRESSED);
  d.index = 2;
  EXPECT_EQ(call(VIDIOC_ENUM_FMT, &d), EINVAL);
  v4l2_frmsizeenum s{};
  s.pixel_format = V4L2_PIX_FMT_YUYV;
  s.index = 1;
  ASSERT_EQ(call(VIDIOC_ENUM_FRAMESIZES, &s), 0);
  EXPECT_EQ(s.discrete.width, 320u);
  s.index = 2;
  EXPECT_EQ(call(VIDIOC_ENUM_FRAMESIZES, &s), EINVAL);
  s.index = 0;
  s.pixel_format = V4L2_PIX_FMT_H264;
  EXPECT_EQ(call(VIDIOC_ENUM_FRAMESIZES, &s), EINVAL);
}

TEST_F(Fixture, SFmtAdjustsInsteadOfRefusing) {
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.pixelformat = V4L2_PIX_FMT_H264;  // not offered: the default format instead
  f.fmt.pix.width = 330;
  f.fmt.pix.height = 250;
  ASSERT_EQ(call(VIDIOC_S_FMT, &f), 0);
  EXPECT_EQ(f.fmt.pix.pixelformat, static_cast<uint32_t>(V4L2_PIX_FMT_MJPEG));
  EXPECT_EQ(f.fmt.pix.width, 320u);
  EXPECT_EQ(f.fmt.pix.height, 240u);
  ASSERT_EQ(set_format(V4L2_PIX_FMT_YUYV, 640, 480), 0);
  v4l2_format g{};
  g.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_EQ(call(VIDIOC_G_FMT, &g), 0);
  EXPECT_EQ(g.fmt.pix.bytesperline, 1280u);
  EXPECT_EQ(g.fmt.pix.sizeimage, 1280u * 480u);
}

TEST_F(Fixture, SParmPicksTheNearestRate) {
  v4l2_streamparm p{};
  p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  p.parm.capture.timeperframe = {1, 20};
  ASSERT_EQ(call(VIDIOC_S_PARM, &p), 0);
  EXPECT_EQ(p.parm.capture.timeperframe.denominator, 15u);
  EXPECT_TRUE(p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
}

TEST_F(Fixture, BufferQueueRulesFollowVideobuf2) {
  ASSERT_EQ(set_format(V4L2_PIX_FMT_YUYV, 320, 240), 0);
  EXPECT_EQ(stream(true), EINVAL) << "STREAMON without buffers";
  v4l2_buffer b{};
  EXPECT_EQ(buffer_call(VIDIOC_DQBUF, 0, &b), EINVAL) << "DQBUF while not streaming";
  ASSERT_EQ(request(1), 0);
  EXPECT_EQ(granted, 2u) << "the driver raises the count to its minimum";
  EXPECT_EQ(set_format(V4L2_PIX_FMT_YUYV, 640, 480), EBUSY) << "S_FMT with buffers allocated";
  EXPECT_EQ(buffer_call(VIDIOC_QBUF, 5, &b), EINVAL) << "index out of range";
  ASSERT_EQ(buffer_call(VIDIOC_QUERYBUF, 1, &b), 0);
  EXPECT_EQ(b.length, 320u * 240u * 2u);
  void* mem = emu.mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, b.m.offset);
  ASSERT_NE(mem, MAP_FAILED);
  ASSERT_EQ(buffer_call(VIDIOC_QBUF, 1, &b), 0);
  EXPECT_EQ(buffer_call(VIDIOC_QBUF, 1, &b), EINVAL) << "a buffer queued twice";
  EXPECT_EQ(request(4), EBUSY) << "REQBUFS while buffers are mapped";
  ASSERT_EQ(stream(true), 0);
  EXPECT_EQ(buffer_call(VIDIOC_DQBUF, 0, &b), EAGAIN) << "non-blocking, nothing done yet";

  // A second file may look but not touch the queue.
  const int other = emu.open("/dev/video0", O_RDWR | O_NONBLOCK);
  v4l2_requestbuffers r{};
  r.count = 2;
  r.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  r.memory = V4L2_MEMORY_MMAP;
  EXPECT_EQ(emu.ioctl(other, VIDIOC_REQBUFS, &r), -1);
  EXPECT_EQ(errno, EBUSY);
  emu.close(other);

  pollfd p{fd, POLLIN, 0};
  ASSERT_EQ(emu.poll(&p, 1, 100), 1);
  EXPECT_TRUE(p.revents & POLLIN);
  ASSERT_EQ(buffer_call(VIDIOC_DQBUF, 0, &b), 0);
  EXPECT_EQ(b.index, 1u);
  EXPECT_EQ(b.bytesused, 320u * 240u * 2u);
  EXPECT_EQ(b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK,
            static_cast<uint32_t>(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC));
  const int64_t ts = b.timestamp.tv_sec * 1'000'000'000LL + b.timestamp.tv_usec * 1000LL;
  EXPECT_LE(ts, emu.monotonic_ns());
  // Nothing queued: no frame can complete, so poll times out (and the clock moved by 50 ms).
  const int64_t before = emu.monotonic_ns();
  EXPECT_EQ(emu.poll(&p, 1, 50), 0);
  EXPECT_EQ(emu.monotonic_ns() - before, 50'000'000);
  EXPECT_GT(emu.stats("/dev/video0").frames_lost_no_buffer, 0u);
  ASSERT_EQ(stream(false), 0);
  EXPECT_TRUE(emu.poll(&p, 1, 0) == 1 && (p.revents & POLLERR)) << "poll when not streaming";
  ASSERT_EQ(emu.munmap(mem, b.length), 0);
  EXPECT_EQ(emu.munmap(mem, b.length), -1);
  ASSERT_EQ(request(0), 0);
}

TEST_F(Fixture, UnplugGivesEnodevAndReplugAFreshDevice) {
  ASSERT_EQ(set_format(V4L2_PIX_FMT_YUYV, 320, 240), 0);
  ASSERT_EQ(request(2), 0);
  v4l2_buffer b{};
  ASSERT_EQ(buffer_call(VIDIOC_QUERYBUF, 0, &b), 0);
  void* mem = emu.mmap(nullptr, b.length, PROT_READ, MAP_SHARED, fd, b.m.offset);
  ASSERT_NE(mem, MAP_FAILED);
  emu.unplug("/dev/video0");
  v4l2_capability cap{};
  EXPECT_EQ(call(VIDIOC_QUERYCAP, &cap), ENODEV);
  pollfd p{fd, POLLIN, 0};
  ASSERT_EQ(emu.poll(&p, 1, 10), 1);
  EXPECT_EQ(p.revents, POLLERR | POLLHUP);
  EXPECT_EQ(emu.open("/dev/video0", O_RDWR), -1);
  EXPECT_EQ(errno, ENOENT);
  EXPECT_TRUE(emu.list_video_devices().empty());
  std::memset(mem, 0, 16);  // the mapping stays valid until munmap
  EXPECT_EQ(emu.munmap(mem, b.length), 0);
  EXPECT_EQ(emu.close(fd), 0);
  emu.replug("/dev/video0");
  fd = emu.open("/dev/video0", O_RDWR | O_NONBLOCK);
  ASSERT_GE(fd, 0);
  EXPECT_EQ(call(VIDIOC_QUERYCAP, &cap), 0);
  v4l2_format g{};
  g.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_EQ(call(VIDIOC_G_FMT, &g), 0);
  EXPECT_EQ(g.fmt.pix.width, 640u) << "a replugged camera starts from its defaults";
}

TEST_F(Fixture, UnknownRequestsAreEnotty) {
  int unused_arg = 0;
  EXPECT_EQ(call(VIDIOC_G_CTRL, &unused_arg), ENOTTY);
  EXPECT_EQ(emu.ioctl(12345, VIDIOC_QUERYCAP, &unused_arg), -1);
  EXPECT_EQ(errno, EBADF);
}
