#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/sim/gltf.hpp>
#include <ego3dpose/sim/procedural.hpp>
#include <ego3dpose/sim/synth.hpp>

#include "stable_hash.hpp"

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

std::string sanitize(const std::string& text) {
  std::string out;
  for (unsigned char c : text) {
    if (std::isalnum(c)) {
      out += static_cast<char>(std::tolower(c));
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
    if (out.size() >= 40) break;
  }
  while (!out.empty() && out.back() == '_')
    out.pop_back();
  return out.empty() ? "motion" : out;
}

// One CSV line's fields; double quotes group commas (no escaped quotes in these files).
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      fields.push_back(field);
      field.clear();
    } else if (c != '\r') {
      field += c;
    }
  }
  fields.push_back(field);
  return fields;
}

// cmu_index.csv: "Subject","Trial #","Motion Description",... → {"001_01": description}.
std::map<std::string, std::string> read_cmu_index(const fs::path& file) {
  std::map<std::string, std::string> out;
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = csv_fields(line);
    if (fields.size() < 3) continue;
    try {
      char key[32];
      std::snprintf(key, sizeof key, "%03d_%02d", std::stoi(fields[0]), std::stoi(fields[1]));
      out[key] = fields[2];
    } catch (const std::exception&) {
      continue;
    }
  }
  return out;
}

// index.csv (mocap/cmu-cgspeed): take_id,subject,trial,description,... → {take_id: description}.
std::map<std::string, std::string> read_take_index(const fs::path& file) {
  std::map<std::string, std::string> out;
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line)) return out;
  const std::vector<std::string> header = csv_fields(line);
  const auto column = [&](const char* name) {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const size_t id_column = column("take_id"), description_column = column("description");
  if (id_column >= header.size() || description_column >= header.size()) {
    log::get("sim")->warn("{}: no take_id and description columns; descriptions not read",
                          file.string());
    return out;
  }
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = csv_fields(line);
    if (fields.size() > std::max(id_column, description_column) && !fields[id_column].empty())
      out[fields[id_column]] = fields[description_column];
  }
  return out;
}

std::vector<std::string> needed_joints(const JointMap& map) {
  std::vector<std::string> names;
  for (const auto& p : map.points)
    names.push_back(p.joint);
  names.push_back(map.head_joint);
  return names;
}

}  // namespace

const char* split_name(Split split) {
  switch (split) {
    case Split::kTrain:
      return "train";
    case Split::kValidation:
      return "validation";
    case Split::kTest:
      return "test";
    case Split::kUnseen:
      return "unseen";
  }
  return "train";
}

Split split_of(const std::string& identity) {
  const uint64_t bucket = mix(fnv1a(identity), 17) % 10;
  return bucket == 0 ? Split::kTest : bucket == 1 ? Split::kValidation : Split::kTrain;
}

void SynthConfig::load(ConfigReader& reader) {
  reader.get("rig", rig);
  reader.get("image_mode", image_mode);
  reader.check(image_mode == "direct256" || image_mode == "native", "image_mode",
               "must be direct256 or native");
  reader.get("sensor", sensor);
  reader.check(sensor == "1024x1024" || sensor == "1280x1024", "sensor",
               "must be 1024x1024 or 1280x1024");
  reader.get("baseline_m", baseline_m);
  reader.check(baseline_m >= 0.0 && baseline_m < 1.0, "baseline_m", "must be in [0, 1) metres");
  reader.get("fps", fps);
  reader.check(fps > 0, "fps", "must be positive");
  reader.get("frames_per_sequence", frames_per_sequence);
  reader.check(frames_per_sequence > 0, "frames_per_sequence", "must be positive");
  reader.get("frame_stride", frame_stride);
  reader.check(frame_stride > 0, "frame_stride", "must be positive");
  reader.get("subjects", subjects);
  reader.check(subjects > 0, "subjects", "must be positive");
  reader.get("motion_paths", motion_paths);
  reader.get("mocap_fraction", mocap_fraction);
  reader.check(mocap_fraction >= 0 && mocap_fraction <= 1, "mocap_fraction", "must be in [0, 1]");
  reader.get("procedural", procedural);
  reader.get("mirror", mirror);
  reader.get("speed_min", speed_min);
  reader.get("speed_max", speed_max);
  reader.check(speed_min > 0 && speed_max >= speed_min, "speed_max",
               "needs 0 < speed_min <= speed_max");
  reader.get("noise_rad", noise_rad);
  reader.get("unseen_takes", unseen_takes);
  for (const std::string& pattern : unseen_takes)
    reader.check(!pattern.empty(), "unseen_takes", "must not hold an empty pattern");
  reader.get("unseen_fraction", unseen_fraction);
  reader.check(unseen_fraction > 0 && unseen_fraction < 1, "unseen_fraction",
               "must be between 0 and 1 (exclusive)");
  reader.get("train_take_fraction", train_take_fraction);
  reader.check(train_take_fraction > 0 && train_take_fraction <= 1, "train_take_fraction",
               "must be in (0, 1]");
  reader.get("augment", augment);
  reader.get("threads", threads);
  reader.check(threads > 0, "threads", "must be positive");
  reader.get("body", body);
  reader.check(body == "capsules" || body == "mesh" || body == "makehuman" || body == "mixed",
               "body", "must be capsules, mesh, makehuman or mixed");
  reader.get("body_meshes", body_meshes);
  reader.get("mesh_fraction", mesh_fraction);
  reader.check(mesh_fraction >= 0 && mesh_fraction <= 1, "mesh_fraction",
               "must be between 0 and 1");
  reader.check(
      !(body == "mesh" || (body == "mixed" && mesh_fraction > 0)) || !body_meshes.empty(),
      "body_meshes",
      "must name at least one .glb file when body is mesh, or mixed with mesh_fraction > 0");
  reader.get("makehuman_pack", makehuman_pack);
  reader.get("makehuman_fraction", makehuman_fraction);
  reader.check(makehuman_fraction >= 0 && mesh_fraction + makehuman_fraction <= 1 + 1e-9,
               "makehuman_fraction",
               "must be at least 0, with mesh_fraction + makehuman_fraction <= 1");
  reader.check(!(body == "makehuman" || (body == "mixed" && makehuman_fraction > 0)) ||
                   !makehuman_pack.empty(),
               "makehuman_pack",
               "must name the MakeHuman pack's folder when body is makehuman, or mixed with "
               "makehuman_fraction > 0");
  ConfigReader m = reader.child("mount");
  std::vector<double> device;
  m.get("device_in_head", device);
  m.check(device.empty() || device.size() == 3, "device_in_head", "must have 3 numbers");
  if (device.size() == 3) mount.device_in_head = {device[0], device[1], device[2]};
  m.get("extra_pitch_deg", mount.extra_pitch_deg);
  m.get("jitter_translation_m", mount.jitter_translation_m);
  m.get("jitter_rotation_deg", mount.jitter_rotation_deg);
  ConfigReader s = reader.child("subject");
  s.get("min_height_m", subject_options.min_height_m);
  s.get("max_height_m", subject_options.max_height_m);
  s.check(subject_options.min_height_m > 0.5 &&
              subject_options.max_height_m >= subject_options.min_height_m,
          "max_height_m", "needs 0.5 < min_height_m <= max_height_m");
  s.get("proportion_jitter", subject_options.proportion_jitter);
  s.get("min_thickness", subject_options.min_thickness);
  s.get("max_thickness", subject_options.max_thickness);
  ConfigReader ph = reader.child("photos");
  photos.load(ph);
  ConfigReader fx = reader.child("camera_effects");
  fx.get("enabled", camera_effects.enabled);
  fx.get("exposure_min_s", camera_effects.exposure_min_s);
  fx.get("exposure_max_s", camera_effects.exposure_max_s);
  fx.check(camera_effects.exposure_min_s > 0 &&
               camera_effects.exposure_max_s >= camera_effects.exposure_min_s &&
               camera_effects.exposure_max_s < 0.2,
           "exposure_max_s", "needs 0 < exposure_min_s <= exposure_max_s < 0.2 seconds");
  fx.get("read_noise_max", camera_effects.read_noise_max);
  fx.check(camera_effects.read_noise_max >= 0, "read_noise_max", "must not be negative");
  fx.get("shot_noise_max", camera_effects.shot_noise_max);
  fx.check(camera_effects.shot_noise_max >= 0, "shot_noise_max", "must not be negative");
  fx.get("exposure_drift", camera_effects.exposure_drift);
  fx.check(camera_effects.exposure_drift >= 0 && camera_effects.exposure_drift < 1,
           "exposure_drift", "must be in [0, 1)");
  ConfigReader im = reader.child("imu");
  im.get("enabled", imu.enabled);
  im.get("rate_hz", imu.rate_hz);
  im.check(imu.rate_hz >= 10.0 && imu.rate_hz <= 2000.0, "rate_hz", "must be 10..2000 Hz");
  ConfigReader a = reader.child("augment_options");
  a.get("noise_std_max", augment_options.noise_std_max);
  a.get("blur_probability", augment_options.blur_probability);
  a.get("blur_sigma_max", augment_options.blur_sigma_max);
  a.get("exposure_range", augment_options.exposure_range);
  a.get("color_shift", augment_options.color_shift);
  a.get("jpeg_probability", augment_options.jpeg_probability);
}

std::string Sequence::relative_path() const {
  char tail[32];
  std::snprintf(tail, sizeof tail, "_%05d", index);
  return environment.name + "/" + subject.id + "/" +
         (clip.unrealego_category.empty() ? std::string("000") : clip.unrealego_category) + "/" +
         clip.category + tail;
}

std::unique_ptr<CameraModel> sensor_camera(const CameraModel& rig_camera,
                                           const std::string& sensor) {
  if (sensor == "1280x1024") {
    if (rig_camera.width() == 1280 && rig_camera.height() == 1024) return rig_camera.clone();
    const double pad = 0.5 * (1280 - rig_camera.width());
    const double pad_v = 0.5 * (1024 - rig_camera.height());
    return rig_camera.transformed(PixelTransform{1.0, 1.0, pad, pad_v}, 1280, 1024);
  }
  return rig_camera.clone();
}

SynthGenerator::SynthGenerator(const SynthConfig& config, const StereoRig& rig,
                               std::unique_ptr<CameraModel> render_left,
                               std::unique_ptr<CameraModel> render_right, uint64_t seed)
    : config_(config), rig_(rig), seed_(seed) {
  if (config_.baseline_m > 0.0) {
    const Eigen::Vector3d mid =
        0.5 * (rig_.T_device_from_left.translation() + rig_.T_device_from_right.translation());
    const double scale = config_.baseline_m / std::max(rig_.baseline_m(), 1e-9);
    for (Eigen::Isometry3d* T : {&rig_.T_device_from_left, &rig_.T_device_from_right}) {
      T->translation() = mid + scale * (T->translation() - mid);
    }
  }
  rays_[0] = std::make_unique<CameraRays>(*render_left);
  rays_[1] = std::make_unique<CameraRays>(*render_right);
  if (config_.camera_effects.enabled) {
    rotation_blur_[0] = std::make_unique<RotationBlur>(*render_left);
    rotation_blur_[1] = std::make_unique<RotationBlur>(*render_right);
  }
  if (config_.photos.fraction > 0) photos_ = PhotoLibrary::load(config_.photos, "");
  masks_[0] = rays_[0]->mask();
  masks_[1] = rays_[1]->mask();
  maps_ = load_joint_maps(default_synth_config_dir());
  load_library();
  if (config_.body == "mesh" || config_.body == "mixed") {
    for (const auto& path : config_.body_meshes)
      meshes_.emplace_back(load_glb(path));
  }
  if (config_.body == "makehuman" || (config_.body == "mixed" && config_.makehuman_fraction > 0)) {
    makehuman_ = std::make_unique<MakeHumanBodyCache>(
        std::make_shared<const MakeHumanPack>(config_.makehuman_pack), seed_);
  }
  if (library_.empty() && !config_.procedural) {
    throw std::invalid_argument("synth: no motion files found and procedural motion is off");
  }
}

void SynthGenerator::load_library() {
  auto logger = log::get("sim");
  std::vector<fs::path> files;
  std::map<std::string, std::string> descriptions;
  for (const auto& entry : config_.motion_paths) {
    if (entry.empty()) continue;
    const fs::path p(entry);
    if (!fs::exists(p)) {
      logger->warn("motion path '{}' does not exist; skipped", entry);
      continue;
    }
    if (fs::is_directory(p)) {
      if (fs::exists(p / "cmu_index.csv")) {
        for (auto& [k, v] : read_cmu_index(p / "cmu_index.csv"))
          descriptions[k] = v;
      }
      if (fs::exists(p / "index.csv")) {
        for (auto& [k, v] : read_take_index(p / "index.csv"))
          descriptions[k] = v;
      }
      std::vector<fs::path> found;
      for (const auto& f : fs::directory_iterator(p)) {
        const std::string name = f.path().filename().string();
        const std::string ext = f.path().extension().string();
        if (ext == ".bvh" || (ext == ".txt" && name.rfind("humanoid3d_", 0) == 0 &&
                              name != "humanoid3d_character.txt")) {
          found.push_back(f.path());
        }
      }
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(p);
    }
  }
  for (const auto& file : files) {
    try {
      SourceMotion motion =
          file.extension() == ".bvh" ? read_bvh(file.string()) : read_deepmimic(file.string());
      const JointMap& map = detect_joint_map(motion, maps_);
      motion = resample(keep_joints(motion, needed_joints(map)), config_.fps);
      LibraryClip clip;
      clip.id = file.stem().string();
      clip.map = &map;
      std::string description = clip.id;
      if (auto it = descriptions.find(clip.id); it != descriptions.end()) description = it->second;
      std::string name = description;
      if (name.rfind("humanoid3d_", 0) == 0) name = name.substr(11);
      clip.category = sanitize(name);
      clip.unrealego_category = unrealego_category_for(description);
      clip.motion = std::move(motion);
      if (matches_any_pattern(clip.id, config_.unseen_takes)) {
        clip.split = Split::kUnseen;
      } else {
        clip.split = split_of("motion:" + clip.id);
        // The take-count ablation keeps a stable share of the training takes.
        if (clip.split == Split::kTrain && config_.train_take_fraction < 1.0 &&
            static_cast<double>(mix(fnv1a("take-share:" + clip.id), 29) % 1000000) >=
                1e6 * config_.train_take_fraction) {
          continue;
        }
      }
      library_.push_back(std::move(clip));
    } catch (const std::exception& e) {
      logger->warn("motion file skipped: {}", e.what());
    }
  }
  has_unseen_ = std::any_of(library_.begin(), library_.end(),
                            [](const LibraryClip& c) { return c.split == Split::kUnseen; });
  if (!config_.unseen_takes.empty() && !has_unseen_) {
    logger->warn("unseen_takes: no motion file matches; the unseen split stays empty");
  }
  logger->info("motion library: {} clips from files ({} held out as unseen), procedural {}",
               library_.size(), unseen_take_ids().size(), config_.procedural ? "on" : "off");
}

std::vector<std::string> SynthGenerator::take_ids(Split split) const {
  std::vector<std::string> ids;
  for (const auto& c : library_) {
    if (c.split == split) ids.push_back(c.id);
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::vector<std::string> SynthGenerator::unseen_take_ids() const {
  return take_ids(Split::kUnseen);
}

Split SynthGenerator::sequence_split(int index) const {
  if (has_unseen_) {
    // Its own draw, so the other splits keep their 80 / 10 / 10 shares of the rest.
    const uint64_t bucket =
        mix(fnv1a("unseen-sequence:" + std::to_string(seed_) + ":" + std::to_string(index)), 23) %
        1000000;
    if (static_cast<double>(bucket) < 1e6 * config_.unseen_fraction) return Split::kUnseen;
  }
  return split_of("sequence:" + std::to_string(seed_) + ":" + std::to_string(index));
}

SynthGenerator::BodyLook SynthGenerator::body_look(int sequence_index) const {
  if (config_.body == "mesh") return BodyLook::kMesh;
  if (config_.body == "makehuman") return BodyLook::kMakeHuman;
  if (config_.body != "mixed") return BodyLook::kCapsules;
  // The first draw of a generator seeded by (seed, sequence): mix() alone is too weak a hash
  // for consecutive indices (their values cluster).
  constexpr uint64_t kMeshDrawSalt = 0x6d657368ULL;  // "mesh": apart from the seed's other uses
  std::mt19937_64 draw(mix(mix(seed_, kMeshDrawSalt), static_cast<uint64_t>(sequence_index)));
  const double x = std::uniform_real_distribution<double>(0.0, 1.0)(draw);
  if (x < config_.mesh_fraction) return BodyLook::kMesh;
  // MakeHuman's share comes after the mesh share, so without it the draw is as it was.
  if (x < config_.mesh_fraction + config_.makehuman_fraction) return BodyLook::kMakeHuman;
  return BodyLook::kCapsules;
}

Sequence SynthGenerator::make_sequence(int index) const {
  std::mt19937_64 rng(mix(seed_, static_cast<uint64_t>(index) + 1000003ULL));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Sequence seq;
  seq.index = index;
  seq.split = sequence_split(index);

  // Subject of this split. Unseen takes are worn by the test split's subjects, so the unseen
  // split differs from test in its motion alone.
  const Split subject_split = seq.split == Split::kUnseen ? Split::kTest : seq.split;
  std::vector<int> pool;
  for (int s = 0; s < config_.subjects; ++s) {
    char id[16];
    std::snprintf(id, sizeof id, "S%03d", s);
    if (split_of(std::string("subject:") + id) == subject_split) pool.push_back(s);
  }
  if (pool.empty()) {
    // Too few subjects for this split: make one beyond the configured count, so subjects are
    // still never shared between splits.
    for (int s = config_.subjects; pool.empty(); ++s) {
      char id[16];
      std::snprintf(id, sizeof id, "S%03d", s);
      if (split_of(std::string("subject:") + id) == subject_split) pool.push_back(s);
    }
  }
  const int subject_index = pool[static_cast<size_t>(rng() % pool.size())];
  seq.subject = random_subject(seed_, subject_index, config_.subject_options);
  seq.subject_index = subject_index;

  const size_t out_frames =
      static_cast<size_t>(config_.frames_per_sequence) * static_cast<size_t>(config_.frame_stride);
  const double speed = config_.speed_min + (config_.speed_max - config_.speed_min) * u(rng);
  RetargetOptions retarget_options;
  retarget_options.lengths = seq.subject.lengths;

  std::vector<const LibraryClip*> files;
  for (const auto& c : library_) {
    if (c.split == seq.split) files.push_back(&c);
  }
  // The unseen split is its takes only (procedural motion is in every other split's pool).
  const bool from_file =
      !files.empty() &&
      (!config_.procedural || u(rng) < config_.mocap_fraction || seq.split == Split::kUnseen);
  if (from_file) {
    const LibraryClip& c = *files[static_cast<size_t>(rng() % files.size())];
    const auto need = static_cast<size_t>(std::ceil(static_cast<double>(out_frames) * speed)) + 2;
    const size_t n = c.motion.num_frames();
    const size_t start = n > need ? static_cast<size_t>(rng() % (n - need)) : 0;
    SourceMotion window = slice(c.motion, start, start + need);
    if (std::abs(speed - 1.0) > 1e-9) window = resample(window, config_.fps, speed);
    seq.clip = retarget(window, *c.map, retarget_options);
    seq.clip.category = c.category;
    seq.clip.unrealego_category = c.unrealego_category;
    seq.motion_id = "motion:" + c.id;
  } else {
    const auto& all = all_procedural_motions();
    const ProceduralMotion type = all[static_cast<size_t>(rng() % all.size())];
    uint64_t variant = rng() % 100000;
    while (split_of("motion:proc_" + std::string(procedural_motion_name(type)) + "_" +
                    std::to_string(variant)) != seq.split) {
      variant = (variant + 1) % 100000;
    }
    ProceduralOptions options;
    options.fps = config_.fps;
    options.duration_s = static_cast<double>(out_frames + 2) / config_.fps * speed;
    options.lengths = seq.subject.lengths;
    seq.clip = generate_procedural(type, variant, options);
    if (std::abs(speed - 1.0) > 1e-9) {
      // Speed: sample the generated clip faster or slower (joint positions interpolated, then
      // re-chained so bone lengths stay exact).
      MotionClip timed = seq.clip;
      timed.frames.clear();
      for (double t = 0; t < static_cast<double>(seq.clip.frames.size() - 1); t += speed) {
        const auto k = static_cast<size_t>(t);
        const double a = t - static_cast<double>(k);
        BodyPose p;
        for (size_t j = 0; j < kNumBodyJoints; ++j) {
          p.p_world[j] =
              (1 - a) * seq.clip.frames[k].p_world[j] + a * seq.clip.frames[k + 1].p_world[j];
        }
        p.R_world_head =
            seq.clip.frames[k].R_world_head.slerp(a, seq.clip.frames[k + 1].R_world_head);
        timed.frames.push_back(p);
      }
      seq.clip = with_lengths(timed, timed.lengths);
    }
    seq.motion_id =
        "motion:proc_" + std::string(procedural_motion_name(type)) + "_" + std::to_string(variant);
  }
  if (config_.mirror && u(rng) < 0.5) seq.clip = mirrored(seq.clip);
  // The IMU rides the motion without the per-frame noise below (see imu_samples()).
  MotionClip clean = config_.imu.enabled ? seq.clip : MotionClip{};
  if (config_.noise_rad > 0) seq.clip = with_noise(seq.clip, config_.noise_rad, rng);
  const Eigen::Vector3d start = seq.clip.frames.front().p_world[kPelvis];
  const double heading = 2 * M_PI * u(rng);
  seq.clip = transformed(seq.clip, heading, Eigen::Vector3d(-start.x(), -start.y(), 0));
  if (config_.imu.enabled)
    seq.imu_clip = transformed(clean, heading, Eigen::Vector3d(-start.x(), -start.y(), 0));

  for (int f = 0; f < config_.frames_per_sequence; ++f) {
    seq.frame_indices.push_back(
        std::min(static_cast<size_t>(f) * static_cast<size_t>(config_.frame_stride),
                 seq.clip.frames.size() - 1));
  }
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (size_t f : seq.frame_indices) {
    for (const auto& p : seq.clip.frames[f].p_world) {
      lo = lo.cwiseMin(p.head<2>());
      hi = hi.cwiseMax(p.head<2>());
    }
  }
  const int environment_index = static_cast<int>(rng() % 50);
  seq.environment = random_environment(seed_, environment_index, lo, hi);
  if (!photos_.empty()) {
    // Per room, from its own stream: a room keeps its photographs in every sequence, and the
    // plan's other draws are untouched.
    constexpr uint64_t kPhotoSalt = 0x70686f74ULL;  // "phot"
    std::mt19937_64 photo_rng(
        mix(mix(seed_, kPhotoSalt), static_cast<uint64_t>(environment_index)));
    if (std::uniform_real_distribution<double>(0.0, 1.0)(photo_rng) < config_.photos.fraction)
      dress_with_photos(seq.environment, photos_, photo_rng);
  }
  seq.T_head_from_device = head_from_device(config_.mount, seq.subject,
                                            mix(seed_, static_cast<uint64_t>(subject_index)));
  // A subject keeps its mesh in every sequence. Neither this nor the mixed draw takes from rng,
  // so every body setting plans the same motions, subjects and rooms.
  const BodyLook look = body_look(index);
  if (!meshes_.empty() && look == BodyLook::kMesh)
    seq.body_mesh = subject_index % static_cast<int>(meshes_.size());
  seq.makehuman_body = makehuman_ && look == BodyLook::kMakeHuman;
  return seq;
}

RenderedFrame SynthGenerator::render_frame(const Sequence& seq, size_t frame, bool with_labels,
                                           bool augment) const {
  RenderedFrame out;
  out.pose = seq.clip.frames.at(seq.frame_indices.at(frame));
  const std::vector<Capsule> capsules = body_capsules(seq.subject, out.pose);
  PosedMesh mesh;
  std::shared_ptr<const MakeHumanBody> human;  // kept while the frame renders
  if (seq.makehuman_body) {
    // Its shape carries the subject's build, so the skin is not widened again (girth 1).
    human = makehuman_->get(seq.subject);
    pose_mesh(human->body, human->surface, 1.0, out.pose, mesh);
  } else if (seq.body_mesh >= 0) {
    pose_mesh(meshes_.at(static_cast<size_t>(seq.body_mesh)), seq.subject, out.pose, mesh);
  }
  const PosedMesh* mesh_in = seq.body_mesh >= 0 || human ? &mesh : nullptr;
  out.T_world_from_device = world_from_head(out.pose) * seq.T_head_from_device;
  for (int eye = 0; eye < 2; ++eye) {
    const auto e = static_cast<size_t>(eye);
    RenderInputs in;
    in.T_world_from_cam =
        out.T_world_from_device * (eye == 0 ? rig_.T_device_from_left : rig_.T_device_from_right);
    in.capsules = &capsules;
    in.mesh = mesh_in;
    in.subject = &seq.subject;
    in.environment = &seq.environment;
    render_view(*rays_[e], in, out.images[e], with_labels ? &out.labels[e] : nullptr);
    out.views[e] =
        compute_ground_truth(rays_[e]->camera(), in.T_world_from_cam, out.pose, capsules, mesh_in);
    if (augment && config_.augment) {
      if (config_.camera_effects.enabled)
        apply_camera_effects(seq, frame, eye, in.T_world_from_cam, out.images[e]);
      std::mt19937_64 rng(mix(mix(seed_, static_cast<uint64_t>(seq.index)), frame * 2 + e));
      augment_image(out.images[e], config_.augment_options, rng, &masks_[e]);
    }
  }
  return out;
}

std::vector<ImuSample> SynthGenerator::imu_samples(const Sequence& seq, size_t frames) const {
  if (frames == 0 || seq.frame_indices.empty()) return {};
  const size_t last_frame = std::min(frames, seq.frame_indices.size()) - 1;
  const double clip_fps = seq.clip.fps > 0 ? seq.clip.fps : config_.fps;
  const auto clip_ns = [&](size_t i) {
    return static_cast<int64_t>(std::llround(1e9 * static_cast<double>(i) / clip_fps));
  };
  // The frames' timeline: frame f at f · frame_stride / fps, that is clip frame
  // frame_indices[f] / fps while the clip lasts.
  const int64_t t0 = clip_ns(seq.frame_indices.front());
  const int64_t t1 = static_cast<int64_t>(
      std::llround(1e9 * static_cast<double>(last_frame) * config_.frame_stride / config_.fps));
  std::vector<int64_t> times;
  std::vector<DevicePose> raw;
  const MotionClip& motion = seq.imu_clip.frames.empty() ? seq.clip : seq.imu_clip;
  for (size_t i = 0; i < motion.frames.size(); ++i) {
    const Eigen::Isometry3d T = world_from_head(motion.frames[i]) * seq.T_head_from_device;
    DevicePose pose;
    pose.R_world_from_device = Eigen::Quaterniond(T.linear());
    if (i > 0 && pose.R_world_from_device.coeffs().dot(raw.back().R_world_from_device.coeffs()) < 0)
      pose.R_world_from_device.coeffs() *= -1.0;
    pose.p_device_in_world = T.translation();
    times.push_back(clip_ns(i));
    raw.push_back(pose);
  }
  // The path is smoothed over a few frames (a Gaussian of 2 frames' σ): mocap's own jitter,
  // differentiated twice at 30 Hz, would be accelerations no head makes.
  constexpr int kRadius = 6;
  constexpr double kSigma = 2.0;
  std::vector<DevicePose> poses(raw.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    Eigen::Vector4d q = Eigen::Vector4d::Zero();
    double total = 0;
    // A symmetric window, narrower near the ends: a one-sided one would pull the path's ends
    // inwards (a kink, tens of m/s² at a walk).
    const int radius =
        static_cast<int>(std::min<size_t>({static_cast<size_t>(kRadius), i, raw.size() - 1 - i}));
    for (int d = -radius; d <= radius; ++d) {
      const auto j = static_cast<std::ptrdiff_t>(i) + d;
      const double w = std::exp(-0.5 * d * d / (kSigma * kSigma));
      p += w * raw[static_cast<size_t>(j)].p_device_in_world;
      q += w * raw[static_cast<size_t>(j)].R_world_from_device.coeffs();
      total += w;
    }
    poses[i].p_device_in_world = p / total;
    poses[i].R_world_from_device = Eigen::Quaterniond(q / total).normalized();
  }
  if (times.size() < 2) {  // a one-frame clip: the device stands still
    times.push_back(times.back() + 1'000'000'000);
    poses.push_back(poses.back());
  }
  const Trajectory path = spline_trajectory(times, poses);
  constexpr uint64_t kImuSalt = 0x696d7530ULL;  // "imu0": apart from the plan's streams
  ImuErrors unit(ImuSpec::bmi088(),
                 mix(mix(seed_, kImuSalt), static_cast<uint64_t>(seq.subject_index)));
  std::vector<ImuSample> samples = ideal_imu_samples(path, t0, t1, config_.imu.rate_hz);
  for (ImuSample& s : samples)
    s = unit.apply(s, 1.0 / config_.imu.rate_hz);
  return samples;
}

void SynthGenerator::apply_camera_effects(const Sequence& seq, size_t frame, int eye,
                                          const Eigen::Isometry3d& T_world_from_cam,
                                          cv::Mat& image) const {
  // The take's exposure and noise: one draw per sequence, apart from the plan's own streams.
  constexpr uint64_t kEffectsSalt = 0x65787073ULL;  // "exps"
  std::mt19937_64 take_rng(mix(mix(seed_, kEffectsSalt), static_cast<uint64_t>(seq.index)));
  const TakeCameraEffects take = draw_take_effects(config_.camera_effects, take_rng);
  // The head's angular velocity at this frame (the cameras turn with it), from the clip's
  // neighbouring frames, in this camera's frame.
  const size_t i = seq.frame_indices.at(frame);
  const size_t a = i + 1 < seq.clip.frames.size() ? i : (i > 0 ? i - 1 : i);
  const size_t b = std::min(a + 1, seq.clip.frames.size() - 1);
  Eigen::Vector3d omega_world = Eigen::Vector3d::Zero();
  if (b > a) {
    const Eigen::AngleAxisd turn(seq.clip.frames[b].R_world_head *
                                 seq.clip.frames[a].R_world_head.conjugate());
    omega_world = turn.angle() * turn.axis() * seq.clip.fps;
  }
  const Eigen::Vector3d omega_cam = T_world_from_cam.linear().transpose() * omega_world;
  rotation_blur_[static_cast<size_t>(eye)]->apply(image, omega_cam, take.exposure_s);
  const double t_s = static_cast<double>(i) / seq.clip.fps;
  image.convertTo(image, CV_8UC3, take.gain_at(t_s));
  add_sensor_noise(image, take.read_noise, take.shot_noise,
                   mix(mix(seed_, kEffectsSalt + 1), static_cast<uint64_t>(seq.index) * 4096 +
                                                         frame * 2 + static_cast<uint64_t>(eye)));
}

}  // namespace ego3dpose::sim
