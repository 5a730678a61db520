// Synthetic-data rendering throughput: stereo pairs per second at 256×256 (the direct path the
// trainer uses), with capsule bodies, the glTF mesh bodies and MakeHuman bodies
// (../shared/data/body, ../shared/data/body/makehuman), and at the native 1024×1024, with both
// cores (--benchmark_filter=.../threads:2).
// EGO3DPOSE_BENCH_DUMP=<dir> also writes one rendered pair there as PNG, for a look.
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <benchmark/benchmark.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace {

using namespace ego3dpose;

std::string rig_path() {
  if (const char* env = std::getenv("EGO3DPOSE_RIG")) return env;
  return (std::filesystem::path(__FILE__).parent_path().parent_path() / "config" / "rigs" /
          "glasses-kb-1024.yaml")
      .string();
}

enum class Look { kCapsules, kMesh, kMakeHuman };

struct Fixture {
  Fixture(bool direct256, Look look) {
    rig = load_rig(rig_path());
    sim::SynthConfig config;
    config.frames_per_sequence = 64;
    const auto body = std::filesystem::path(__FILE__).parent_path().parent_path().parent_path() /
                      "shared" / "data" / "body";
    if (look == Look::kMesh) {
      config.body = "mesh";
      config.body_meshes = {(body / "human-male.glb").string(),
                            (body / "human-female.glb").string()};
    } else if (look == Look::kMakeHuman) {
      config.body = "makehuman";
      config.makehuman_pack = (body / "makehuman").string();
    }
    std::unique_ptr<CameraModel> left, right;
    if (direct256) {
      preproc::PreprocConfig pc;
      left = preproc::ViewPreprocessor(preproc::plan_egocap_crop(*rig.left, 256, false), pc)
                 .output_camera(*rig.left);
      right = preproc::ViewPreprocessor(preproc::plan_egocap_crop(*rig.right, 256, false), pc)
                  .output_camera(*rig.right);
    } else {
      left = rig.left->clone();
      right = rig.right->clone();
    }
    generator =
        std::make_unique<sim::SynthGenerator>(config, rig, std::move(left), std::move(right), 1);
    for (int i = 0; i < 8; ++i)
      sequences.push_back(generator->make_sequence(i));
    // Bodies are built once per subject and kept: build them before timing.
    for (const auto& seq : sequences)
      generator->render_frame(seq, 0);
    if (const char* dir = std::getenv("EGO3DPOSE_BENCH_DUMP")) {
      const auto frame = generator->render_frame(sequences[0], 10);
      const std::string tag =
          std::string(direct256 ? "256" : "native") + (look == Look::kMesh        ? "_mesh"
                                                       : look == Look::kMakeHuman ? "_makehuman"
                                                                                  : "");
      cv::imwrite(std::string(dir) + "/bench_left_" + tag + ".png", frame.images[0]);
      cv::imwrite(std::string(dir) + "/bench_right_" + tag + ".png", frame.images[1]);
    }
  }
  StereoRig rig;
  std::unique_ptr<sim::SynthGenerator> generator;
  std::vector<sim::Sequence> sequences;
};

Fixture& fixture(bool direct256, Look look = Look::kCapsules) {
  if (look == Look::kMesh) {
    static Fixture f256_mesh(true, Look::kMesh);
    return f256_mesh;
  }
  if (look == Look::kMakeHuman) {
    static Fixture f256_makehuman(true, Look::kMakeHuman);
    return f256_makehuman;
  }
  static Fixture f256(true, Look::kCapsules);
  if (direct256) return f256;
  static Fixture native(false, Look::kCapsules);
  return native;
}

// One stereo pair per iteration: render both views, ground truth and augmentation.
void render_pairs(benchmark::State& state, bool direct256, Look look = Look::kCapsules) {
  Fixture& f = fixture(direct256, look);
  size_t k = static_cast<size_t>(state.thread_index()) * 7;
  for (auto _ : state) {
    const auto& seq = f.sequences[k % f.sequences.size()];
    auto frame = f.generator->render_frame(seq, k % seq.frame_indices.size());
    benchmark::DoNotOptimize(frame.images[0].data);
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_StereoPair256(benchmark::State& state) {
  render_pairs(state, true);
}
void BM_StereoPair256Mesh(benchmark::State& state) {
  render_pairs(state, true, Look::kMesh);
}
void BM_StereoPair256MakeHuman(benchmark::State& state) {
  render_pairs(state, true, Look::kMakeHuman);
}
void BM_StereoPairNative1024(benchmark::State& state) {
  render_pairs(state, false);
}

void BM_MakeSequence(benchmark::State& state) {
  Fixture& f = fixture(true);
  int i = 100;
  for (auto _ : state)
    benchmark::DoNotOptimize(f.generator->make_sequence(i++).clip.frames.size());
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_StereoPair256)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StereoPair256Mesh)
    ->Threads(1)
    ->Threads(2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StereoPair256MakeHuman)
    ->Threads(1)
    ->Threads(2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StereoPairNative1024)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MakeSequence)->Unit(benchmark::kMillisecond);

}  // namespace
