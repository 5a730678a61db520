// Synthetic views with mesh bodies: a subject keeps its mesh, the images show the body exactly
// where its pixels' rays hit the posed mesh (the renderer's tile culling loses nothing), and the
// same seed renders the same images; mixed bodies change only the look of the planned sequences.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {
namespace {

const std::string kBody = std::string(EGO3DPOSE_SHARED_DIR) + "/data/body/";

std::unique_ptr<SynthGenerator> mesh_generator(uint64_t seed, const std::string& body = "mesh",
                                               double mesh_fraction = 0.5) {
  const StereoRig rig =
      load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
  SynthConfig c;
  c.frames_per_sequence = 4;
  c.motion_paths.clear();  // procedural motion only
  c.body = body;
  c.mesh_fraction = mesh_fraction;
  c.body_meshes = {kBody + "human-male.glb", kBody + "human-female.glb"};
  auto camera = [&](const CameraModel& native) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(native, 256, false),
                                     preproc::PreprocConfig{})
        .output_camera(native);
  };
  return std::make_unique<SynthGenerator>(c, rig, camera(*rig.left), camera(*rig.right), seed);
}

TEST(MeshRender, TheBodyShowsExactlyWhereThePixelsRaysHitThePosedMesh) {
  const auto generator = mesh_generator(4);
  const std::array<MeshBody, 2> bodies{MeshBody(load_glb(kBody + "human-male.glb")),
                                       MeshBody(load_glb(kBody + "human-female.glb"))};
  int body_pixels = 0;
  for (int index = 0; index < 3; ++index) {
    const Sequence seq = generator->make_sequence(index);
    ASSERT_GE(seq.body_mesh, 0);
    const RenderedFrame frame = generator->render_frame(seq, 1, true, false);
    PosedMesh mesh;
    pose_mesh(bodies[static_cast<size_t>(seq.body_mesh)], seq.subject, frame.pose, mesh);
    for (int eye = 0; eye < 2; ++eye) {
      const CameraRays rays(generator->render_camera(eye));
      const Eigen::Isometry3d T_world_from_cam =
          frame.T_world_from_device *
          (eye == 0 ? generator->rig().T_device_from_left : generator->rig().T_device_from_right);
      const Eigen::Vector3f origin = T_world_from_cam.translation().cast<float>();
      const Eigen::Matrix3f R = T_world_from_cam.linear().cast<float>();
      const cv::Mat& labels = frame.labels[static_cast<size_t>(eye)];
      int mismatches = 0;
      for (int y = 0; y < rays.height(); ++y) {
        for (int x = 0; x < rays.width(); ++x) {
          const size_t i = static_cast<size_t>(y * rays.width() + x);
          if (rays.radius()[i] < 0.0f) continue;
          TriangleBvh::Hit hit;
          const bool expected = mesh.bvh.intersect(origin, R * rays.rays()[i], 1e-4f, 1e30f, hit);
          const bool shown = labels.at<uint8_t>(y, x) != kBackgroundLabel;
          mismatches += expected != shown;
          body_pixels += shown;
        }
      }
      EXPECT_EQ(mismatches, 0) << "sequence " << index << " eye " << eye;
    }
  }
  EXPECT_GT(body_pixels, 1000);
}

TEST(MeshRender, TheSameSeedRendersTheSameImagesAndASubjectKeepsItsMesh) {
  const auto a = mesh_generator(9);
  const auto b = mesh_generator(9);
  const Sequence sa = a->make_sequence(2);
  const Sequence sb = b->make_sequence(2);
  EXPECT_EQ(sa.subject.id, sb.subject.id);
  EXPECT_EQ(sa.body_mesh, sb.body_mesh);
  const RenderedFrame fa = a->render_frame(sa, 0, false, false);
  const RenderedFrame fb = b->render_frame(sb, 0, false, false);
  EXPECT_EQ(cv::norm(fa.images[0], fb.images[0], cv::NORM_INF), 0.0);
  for (int index = 0; index < 6; ++index) {
    const Sequence s = a->make_sequence(index);
    for (int other = 0; other < 6; ++other) {
      const Sequence t = a->make_sequence(other);
      if (s.subject.id == t.subject.id) {
        EXPECT_EQ(s.body_mesh, t.body_mesh);
      }
    }
  }
}

TEST(MeshRender, MixedBodiesDrawEachSequencesLookWithoutChangingThePlan) {
  const auto capsules = mesh_generator(9, "capsules");
  const auto mixed = mesh_generator(9, "mixed", 0.5);
  const auto all_mesh = mesh_generator(9, "mixed", 1.0);
  const auto no_mesh = mesh_generator(9, "mixed", 0.0);
  const int sequences = 40;
  int with_mesh = 0;
  for (int index = 0; index < sequences; ++index) {
    const Sequence c = capsules->make_sequence(index);
    const Sequence m = mixed->make_sequence(index);
    // The same motion, subject, room and placement as with capsules: only the look differs.
    EXPECT_EQ(m.motion_id, c.motion_id);
    EXPECT_EQ(m.subject.id, c.subject.id);
    ASSERT_EQ(m.clip.frames.size(), c.clip.frames.size());
    EXPECT_EQ(m.clip.frames.back().p_world[0], c.clip.frames.back().p_world[0]);
    EXPECT_EQ(c.body_mesh, -1);
    with_mesh += m.body_mesh >= 0 ? 1 : 0;
    EXPECT_GE(all_mesh->make_sequence(index).body_mesh, 0);
    EXPECT_EQ(no_mesh->make_sequence(index).body_mesh, -1);
  }
  // Binomial(40, 0.5): outside 10..30 with probability below 0.2 %; the draw is fixed by the seed.
  EXPECT_GT(with_mesh, 10);
  EXPECT_LT(with_mesh, 30);
}

}  // namespace
}  // namespace ego3dpose::sim
