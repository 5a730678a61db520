// `ego3dpose synth --out DIR --frames N --seed S [--config FILE] [--sequence]`: renders a
// synthetic egocentric stereo dataset in the UnrealEgo layout (docs/datasets.md), resumable (a
// frame whose JSON exists is kept), with split files, a manifest and a contact sheet.
// With --sequence: one continuous take in the EuRoC/TUM-VI layout, for replay.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/contact_sheet.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/synth.hpp>

#include "commands.hpp"
#include "synth_setup.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;

struct SynthArgs {
  std::string out;
  int frames = 0;
  uint64_t seed = 0;
  std::string config;
  std::string rig;  // --rig: instead of the config's
  bool sequence = false;
  int threads = 0;
  int sheet_frames = 16;
};

void write_png(const std::string& path, const cv::Mat& image) {
  std::vector<uint8_t> buf;
  if (!cv::imencode(".png", image, buf, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    throw std::runtime_error(path + ": PNG encoding failed");
  }
  data::write_file_replace(path, buf.data(), buf.size());
}

class Progress {
 public:
  explicit Progress(size_t total) : total_(total), start_(std::chrono::steady_clock::now()) {}
  void add(size_t n, bool rendered) {
    std::lock_guard<std::mutex> lock(mutex_);
    done_ += n;
    if (rendered) rendered_ += n;
    const auto now = std::chrono::steady_clock::now();
    if (done_ < total_ && now - last_ < std::chrono::milliseconds(200)) return;
    last_ = now;
    const double secs = std::chrono::duration<double>(now - start_).count();
    const double rate = secs > 0 ? static_cast<double>(rendered_) / secs : 0.0;
    const int width = 40;
    const int filled = total_ ? static_cast<int>(width * done_ / total_) : width;
    std::fprintf(stderr, "\r[%s%s] %zu/%zu frames  %.1f pairs/s ",
                 std::string(static_cast<size_t>(filled), '#').c_str(),
                 std::string(static_cast<size_t>(width - filled), '.').c_str(), done_, total_,
                 rate);
    if (done_ >= total_) std::fprintf(stderr, "\n");
  }
  double rate() const {
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return secs > 0 ? static_cast<double>(rendered_) / secs : 0.0;
  }
  size_t rendered() const { return rendered_; }

 private:
  std::mutex mutex_;
  size_t total_, done_ = 0, rendered_ = 0;
  std::chrono::steady_clock::time_point start_, last_;
};

std::vector<data::JointState> states_of(const data::FrameRecord& r, int view) {
  std::vector<data::JointState> s;
  for (const auto& j : unrealego_skeleton().joints()) {
    const auto& jr = r.joints.at(j.name);
    const auto v = static_cast<size_t>(view);
    s.push_back(!jr.in_view[v]   ? data::JointState::kOutOfView
                : jr.occluded[v] ? data::JointState::kOccluded
                                 : data::JointState::kVisible);
  }
  return s;
}

void run_synth(const SynthArgs& args) {
  auto logger = log::get("sim");
  SynthSetup setup = load_synth_setup(args.config, args.rig);
  sim::SynthConfig& config = setup.config;
  if (args.threads > 0) config.threads = args.threads;
  if (args.sequence) {
    config.frames_per_sequence = args.frames;
    config.frame_stride = 1;
    config.augment = false;  // a replayed take looks like one camera's stream
  }
  const StereoRig& rig = setup.rig;
  std::array<std::unique_ptr<CameraModel>, 2>& render = setup.render;
  StereoRig out_rig = rig;
  out_rig.name = rig.name + (config.image_mode == "direct256" ? "-256" : "-" + config.sensor);
  out_rig.left = render[0]->clone();
  out_rig.right = render[1]->clone();
  const int width = render[0]->width(), height = render[0]->height();
  sim::SynthGenerator generator(config, rig, std::move(render[0]), std::move(render[1]), args.seed);
  out_rig.T_device_from_left = generator.rig().T_device_from_left;  // after any baseline change
  out_rig.T_device_from_right = generator.rig().T_device_from_right;
  fs::create_directories(args.out);
  // Resuming into a folder made with another seed or image mode would mix two datasets.
  const fs::path manifest_path = fs::path(args.out) / "manifest.json";
  if (fs::exists(manifest_path)) {
    std::ifstream in(manifest_path);
    std::ostringstream buffer;
    buffer << in.rdbuf();
    const std::string text = buffer.str();
    bool same = true;
    try {
      const nlohmann::json old = nlohmann::json::parse(text);
      same = old.at("seed").get<uint64_t>() == args.seed &&
             old.at("image_mode").get<std::string>() == config.image_mode &&
             old.at("sequence_mode").get<bool>() == args.sequence;
    } catch (const nlohmann::json::exception&) {
      same = true;  // an unreadable manifest is rewritten at the end
    }
    if (!same) {
      throw std::runtime_error(manifest_path.string() +
                               ": this folder holds a dataset made with another seed, image mode "
                               "or --sequence setting; use a new --out folder");
    }
  }
  save_rig(out_rig, (fs::path(args.out) / "rig.yaml").string());

  if (args.sequence) {
    const sim::Sequence seq = generator.make_sequence(0);
    data::EurocWriter writer(args.out, out_rig);
    Progress progress(static_cast<size_t>(args.frames));
    const auto dt_ns = static_cast<int64_t>(std::llround(1e9 / config.fps));
    for (int f = 0; f < args.frames; ++f) {
      const int64_t t = 1'000'000'000LL + f * dt_ns;
      if (writer.has_frame(t)) {
        progress.add(1, false);
        continue;
      }
      const auto frame = generator.render_frame(seq, static_cast<size_t>(f));
      writer.write_ground_truth(t, data::frame_to_json(frame_record(seq, frame, width, height, t)));
      writer.write_frame(t, frame.images[0], frame.images[1]);
      progress.add(1, true);
    }
    writer.finish();
    // EuRoC's imu0/data.csv, on the frames' clock (frame f at 1 s + f / fps): the IMU's timeline
    // is the motion's, which only matches when every motion frame is a frame.
    if (config.imu.enabled && config.frame_stride == 1) {
      std::vector<ImuSample> imu = generator.imu_samples(seq, static_cast<size_t>(args.frames));
      for (ImuSample& s : imu)
        s.t_ns += 1'000'000'000LL;
      fs::create_directories(fs::path(args.out) / "mav0" / "imu0");
      data::write_imu_csv((fs::path(args.out) / "mav0" / "imu0" / "data.csv").string(), imu);
    } else if (config.imu.enabled) {
      log::get("sim")->warn(
          "synth --sequence: no imu0/data.csv (frame_stride {} plays the motion "
          "faster than it was captured; set frame_stride: 1 for an IMU)",
          config.frame_stride);
    }
    nlohmann::json manifest = {{"generator", "ego3dpose synth --sequence"},
                               {"seed", args.seed},
                               {"frames", args.frames},
                               {"image_mode", config.image_mode},
                               {"sequence_mode", true},
                               {"sequence", seq.relative_path()}};
    write_file_atomically(manifest_path.string(), manifest.dump(2) + "\n");
    std::cout << fmt::format("wrote a {}-frame sequence ({}) to {}\n", args.frames,
                             seq.relative_path(), args.out);
    return;
  }

  const int per_seq = config.frames_per_sequence;
  const int num_seq = (args.frames + per_seq - 1) / per_seq;
  std::vector<std::string> seq_paths(static_cast<size_t>(num_seq));
  std::vector<sim::Split> seq_splits(static_cast<size_t>(num_seq));
  Progress progress(static_cast<size_t>(args.frames));
  std::atomic<int> next_seq{0};
  std::mutex error_mutex;
  std::string first_error;
  auto worker = [&] {
    while (true) {
      const int s = next_seq++;
      if (s >= num_seq) return;
      try {
        const sim::Sequence seq = generator.make_sequence(s);
        const std::string rel = seq.relative_path();
        seq_paths[static_cast<size_t>(s)] = rel;
        seq_splits[static_cast<size_t>(s)] = seq.split;
        const fs::path dir = fs::path(args.out) / rel;
        fs::create_directories(dir / "json");
        fs::create_directories(dir / "fisheye_final_image" / "camera_left");
        fs::create_directories(dir / "fisheye_final_image" / "camera_right");
        const int n = std::min(per_seq, args.frames - s * per_seq);
        for (int f = 0; f < n; ++f) {
          const std::string stem = "frame_" + std::to_string(f);
          const fs::path json = dir / "json" / (stem + ".json");
          if (fs::exists(json)) {  // resuming: the JSON is written last
            progress.add(1, false);
            continue;
          }
          const auto frame = generator.render_frame(seq, static_cast<size_t>(f));
          write_png((dir / "fisheye_final_image" / "camera_left" / (stem + ".png")).string(),
                    frame.images[0]);
          write_png((dir / "fisheye_final_image" / "camera_right" / (stem + ".png")).string(),
                    frame.images[1]);
          const int64_t t =
              static_cast<int64_t>(std::llround(1e9 * f * config.frame_stride / config.fps));
          data::write_frame_json(json.string(), frame_record(seq, frame, width, height, t));
          progress.add(1, true);
        }
        // The subject's IMU over the sequence's frames, on their timeline (deterministic, so a
        // resumed run writes the same file again).
        if (config.imu.enabled) {
          fs::create_directories(dir / "imu0");
          data::write_imu_csv((dir / "imu0" / "data.csv").string(),
                              generator.imu_samples(seq, static_cast<size_t>(n)));
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (first_error.empty()) first_error = e.what();
        next_seq = num_seq;
        return;
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < config.threads; ++t)
    threads.emplace_back(worker);
  for (auto& t : threads)
    t.join();
  if (!first_error.empty()) throw std::runtime_error(first_error);

  std::array<std::vector<std::string>, sim::kNumSplits> splits;
  for (size_t s = 0; s < seq_paths.size(); ++s)
    splits[static_cast<size_t>(seq_splits[s])].push_back(seq_paths[s]);
  const std::vector<std::string> unseen_takes = generator.unseen_take_ids();
  for (sim::Split sp :
       {sim::Split::kTrain, sim::Split::kValidation, sim::Split::kTest, sim::Split::kUnseen}) {
    // unseen.txt only where the config holds takes out (the older benchmarks have none).
    if (sp == sim::Split::kUnseen && unseen_takes.empty()) continue;
    data::write_split(args.out, sim::split_name(sp), splits[static_cast<size_t>(sp)]);
  }

  // Contact sheet: frames spread over the dataset, read back from disk.
  std::vector<cv::Mat> tiles;
  std::vector<std::string> captions;
  const int sheet = std::min(args.sheet_frames, args.frames);
  for (int k = 0; k < sheet; ++k) {
    const int index = static_cast<int>(static_cast<int64_t>(k) * args.frames / std::max(sheet, 1));
    const int s = index / per_seq, f = index % per_seq;
    const auto frames =
        data::list_sequence((fs::path(args.out) / seq_paths[static_cast<size_t>(s)]).string());
    if (static_cast<size_t>(f) >= frames.size()) continue;
    const auto& ref = frames[static_cast<size_t>(f)];
    const data::FrameRecord rec = data::read_frame_json(ref.json_path);
    const cv::Mat left = cv::imread(ref.image_paths[0]);
    if (left.empty()) continue;
    tiles.push_back(data::draw_skeleton(left, rec.pts2d(0, ref.json_path), states_of(rec, 0)));
    captions.push_back(fmt::format("{} {} {}", rec.subject, rec.unrealego_category, rec.category));
  }
  const cv::Mat sheet_image = data::contact_sheet(tiles, captions, 4);
  write_png((fs::path(args.out) / "contact_sheet.png").string(), sheet_image);

  nlohmann::json manifest;
  manifest["generator"] = "ego3dpose synth";
  manifest["seed"] = args.seed;
  manifest["sequence_mode"] = false;
  manifest["frames"] = args.frames;
  manifest["sequences"] = num_seq;
  manifest["image_size"] = {width, height};
  manifest["image_mode"] = config.image_mode;
  manifest["rig"] = config.rig;
  manifest["config"] = setup.config_path;
  manifest["motion_clips_from_files"] = generator.library_size();
  manifest["split_sequences"] = {
      {"train", splits[0].size()}, {"validation", splits[1].size()}, {"test", splits[2].size()}};
  // Which takes each split's motion comes from (procedural motion aside): the record that the
  // unseen takes are in no other split.
  nlohmann::json takes;
  for (sim::Split sp :
       {sim::Split::kTrain, sim::Split::kValidation, sim::Split::kTest, sim::Split::kUnseen}) {
    takes[sim::split_name(sp)] = generator.take_ids(sp);
  }
  manifest["split_takes"] = takes;
  if (!unseen_takes.empty()) {
    manifest["split_sequences"]["unseen"] = splits[3].size();
    manifest["unseen_takes"] = unseen_takes;
  }
  manifest["rendered_this_run"] = progress.rendered();
  manifest["pairs_per_second_this_run"] = progress.rate();
  write_file_atomically((fs::path(args.out) / "manifest.json").string(), manifest.dump(2) + "\n");
  std::cout << fmt::format(
      "{} frames in {} sequences at {}x{} in {} (train/validation/test{} sequences "
      "{}/{}/{}{}); rendered {} this run at {:.1f} pairs/s; contact sheet {}\n",
      args.frames, num_seq, width, height, args.out, unseen_takes.empty() ? "" : "/unseen",
      splits[0].size(), splits[1].size(), splits[2].size(),
      unseen_takes.empty() ? std::string() : fmt::format("/{}", splits[3].size()),
      progress.rendered(), progress.rate(), (fs::path(args.out) / "contact_sheet.png").string());
}

}  // namespace

void add_synth_command(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  auto* cmd = app.add_subcommand("synth", "Render a synthetic egocentric stereo dataset");
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--frames", args->frames, "Number of stereo frames")
      ->required()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", args->seed, "Random seed (the same seed gives the same dataset)")
      ->required();
  cmd->add_option("--config", args->config, "Synth config (default config/synth/default.yaml)");
  cmd->add_option("--rig", args->rig,
                  "Render through this rig file instead of the config's (your own headset: "
                  "docs/own-headset.md)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--sequence", args->sequence,
                "One continuous take in the EuRoC/TUM-VI layout (mav0/cam0, cam1) for replay");
  cmd->add_option("--threads", args->threads, "Worker threads (default: the config's)");
  cmd->add_option("--contact-sheet-frames", args->sheet_frames, "Frames on the contact sheet");
  cmd->callback([args] { run_synth(*args); });
}

}  // namespace ego3dpose::app
