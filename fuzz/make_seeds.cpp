// Writes the seed corpora of fuzz/corpus/ from the project's own files and encoders, so the
// seeds follow the formats as they change: fuzz_make_seeds <source dir>/fuzz/corpus <source dir>
//
// Seeds are small (a few KB): libFuzzer mutates from them, so they need each format's
// structure, not realistic sizes.

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/capture/mjpeg.hpp>
#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/unrealego_format.hpp>
#include <ego3dpose/model/checkpoint_format.hpp>
#include <ego3dpose/publish/wire.hpp>

#include "fuzz_support.hpp"

namespace fs = std::filesystem;
using namespace ego3dpose;

namespace {

fs::path g_corpus;

void seed(const std::string& target, const std::string& name, const std::string& bytes) {
  const fs::path dir = g_corpus / target;
  fs::create_directories(dir);
  std::ofstream out(dir / name, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + (dir / name).string());
}

std::string read_text(const fs::path& path) {
  return read_file(path.string());
}

void config_seeds(const fs::path& source) {
  seed("config", "ego3dpose.yaml", read_text(source / "config/ego3dpose.yaml"));
  seed("config", "synth_default.yaml", read_text(source / "config/synth/default.yaml"));
  seed("config", "overrides.yaml",
       "#!publish.tcp.port=7001;logging.level=debug;pipeline.threaded=false\n" +
           read_text(source / "config/ego3dpose.yaml").substr(0, 1500));
  seed("config", "minimal.yaml", "logging: {level: warn, modules: {capture: debug}}\n");
}

void rig_seeds(const fs::path& source) {
  const std::string rig = read_text(source / "config/rigs/glasses-kb-1024.yaml");
  seed("rig", "glasses-kb-1024.yaml", rig);
  // A rig whose left camera is a calibration file beside it (the second part of the input).
  const std::string unrealego_json = R"({"name": "unreal_ego_pose", "size": [1024, 1024],
 "imageCircleRadius": 512, "image_center": [511.1, 510.9],
 "polynomialC2W": [-516.77, 0, 0.0018276, -9.4584e-06, 4.4604e-08, -9.4348e-11, 8.0998e-14],
 "polynomialW2C": [541.08, 134.0, -53.83, 60.96, -24.78, 12.45, -30.24, 26.9, 116.38],
 "affine": [0.99999, -3.6e-05, -4.9e-05]})";
  seed("rig", "file_camera.yaml",
       "name: file-camera\nleft:\n  camera: {file: calib.dat, format: unrealego_json}\n"
       "  T_device_from_cam: {translation: [-0.05, 0, 0], rotation_wxyz: [1, 0, 0, 0]}\n"
       "right:\n  camera: {model: ocam, width: 64, height: 64, poly_world2cam: [30, 10, 1],\n"
       "    poly_cam2world: [-30, 0, 0.01], center: [32, 32], affine: [1, 0, 0]}\n"
       "  T_device_from_cam: {translation: [0.05, 0, 0]}\n" +
           std::string(fuzz::kPartSeparator) + unrealego_json);
  seed("calib_unrealego", "unrealego.json", unrealego_json);
  seed("rig", "regression_nan_focal_length.yaml",
       "name: nan\nleft:\n  camera: {model: kannala_brandt, width: 64, height: 64, fx: .nan, "
       "fy: 30, cx: 32, cy: 32}\nright:\n  camera: {model: kannala_brandt, width: 64, height: 64, "
       "fx: 30, fy: 30, cx: 32, cy: 32}\n");
}

void calibration_seeds() {
  seed("calib_ocam", "calib_results.txt",
       "#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB)\n\n"
       "5 -2.8e+02 0.0 1.8e-03 -9.4e-06 4.4e-08\n\n"
       "#polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB)\n\n"
       "9 400.5 250.2 -20.1 30.3 10.2 -5.5 2.25 1.5 0.25\n\n"
       "#center: \"row\" and \"column\", starting from 0 (C convention)\n\n500.25 640.75\n\n"
       "#affine parameters \"c\", \"d\", \"e\"\n\n1.0002 0.0001 -0.0003\n\n"
       "#image size: \"height\" and \"width\"\n\n1024 1280\n");
  seed("calib_opencv", "fisheye.yaml",
       "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 1024\ncamera_matrix: !!opencv-matrix\n"
       "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 380.5, 0., 640.2, 0., 380.1, 512.7, 0., 0., "
       "1. ]\n"
       "distortion_coefficients: !!opencv-matrix\n   rows: 4\n   cols: 1\n   dt: d\n"
       "   data: [ 0.012, -0.004, 0.001, -0.0002 ]\n");
  seed("calib_opencv", "fisheye_k_d.yaml",
       "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\nK: !!opencv-matrix\n   rows: 3\n"
       "   cols: 3\n   dt: d\n   data: [ 190., 0., 320., 0., 190., 240., 0., 0., 1. ]\n"
       "D: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0., 0., 0., 0. ]\n");
  // Values that parse but no camera has (each once got past validation): the loaders must
  // refuse them with CalibrationError, and a camera that loads must have finite parameters.
  seed("calib_opencv", "regression_nan_focal_length.yaml",
       "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\nK: [ .nan, 0., 320., 0., 190., "
       "240., 0., 0., 1. ]\nD: [ 0., 0., 0., 0. ]\n");
  seed("calib_opencv", "regression_radius_not_a_number.yaml",
       "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\nK: [ 190., 0., 320., 0., 190., "
       "240., 0., 0., 1. ]\nD: [ 0., 0., 0., 0. ]\nimage_circle_radius: abc\n");
  seed("calib_ocam", "regression_nan_affine.txt",
       "#cam2world\n\n2 -30 0.01\n\n#world2cam\n\n2 30 10\n\n#center\n\n32 32\n\n"
       "#affine\n\nnan 0 0\n\n#size\n\n64 64\n");
}

void mjpeg_seeds() {
  capture::MjpegEncoder encoder;
  const int sizes[][2] = {{64, 48}, {32, 32}, {16, 8}};
  for (size_t s = 0; s < 3; ++s) {
    cv::Mat bgr(sizes[s][1], sizes[s][0], CV_8UC3);
    for (int y = 0; y < bgr.rows; ++y) {
      for (int x = 0; x < bgr.cols; ++x) {
        bgr.at<cv::Vec3b>(y, x) =
            cv::Vec3b(static_cast<uint8_t>(4 * x), static_cast<uint8_t>(5 * y),
                      static_cast<uint8_t>(2 * (x + y)));
      }
    }
    std::vector<uint8_t> jpeg(capture::MjpegEncoder::max_size(bgr.cols, bgr.rows));
    const size_t n = encoder.encode(bgr, 70, jpeg.data(), jpeg.size());
    if (n == 0) throw std::runtime_error("MjpegEncoder failed");
    // First byte: index of the expected size in fuzz_mjpeg.cpp's kSizes.
    std::string with_tables(1, static_cast<char>(s));
    with_tables.append(reinterpret_cast<const char*>(jpeg.data()), n);
    seed("mjpeg", "frame_" + std::to_string(s) + ".jpg", with_tables);
    // What a table-less UVC camera sends.
    std::vector<uint8_t> stripped(n);
    const size_t m = capture::strip_huffman_tables(jpeg.data(), n, stripped.data());
    std::string without(1, static_cast<char>(s));
    without.append(reinterpret_cast<const char*>(stripped.data()), m);
    seed("mjpeg", "frame_" + std::to_string(s) + "_no_dht.jpg", without);
  }
}

void wire_seeds() {
  using namespace ego3dpose::publish;
  SubscribeMessage subscribe;
  subscribe.format = Format::kJson;
  subscribe.max_rate_hz = 30.0f;
  subscribe.status = false;
  const PingMessage ping{0x0123456789abcdefull};
  const std::vector<ClientMessage> client = {subscribe, ping, SubscribeMessage{}};
  std::string stream(1, '\x07');  // fuzz_client_stream: read size 8
  for (size_t i = 0; i < client.size(); ++i) {
    const std::string b = encode_binary(client[i]);
    const std::string j = encode_json(client[i]);
    seed("client_message", "binary_" + std::to_string(i), b);
    seed("client_message", "json_" + std::to_string(i), j);
    stream += b + j;
  }
  // Issue 38: a repeated key is a bad message, not the last value winning.
  const std::string repeated = "{\"type\":\"ping\",\"type\":\"subscribe\",\"token\":1}";
  seed("client_message", "regression_repeated_key", repeated);
  seed("client_stream", "mixed", stream);
  seed("client_stream", "regression_repeated_key", std::string(1, '\x03') + repeated + "\n");
  seed("client_stream", "json_lines",
       std::string(1, '\x00') + encode_json(client[0]) + "\n  " + encode_json(client[1]));

  PoseFrame pose;
  pose.sequence = 42;
  pose.valid = true;
  pose.confidence = 0.75f;
  pose.times.capture_ns = 1000;
  pose.times.published_ns = 2000;
  for (size_t i = 0; i < pose.joints_m.size(); ++i)
    pose.joints_m[i] = 0.01f * static_cast<float>(i);
  for (size_t i = 0; i < pose.limb_directions.size(); ++i)
    pose.limb_directions[i] = 0.5f - 0.02f * static_cast<float>(i);
  PipelineStatus status;
  status.time_ns = 123;
  status.state = "running";
  status.source = "replay data/seq";
  status.frames_in_per_s = 30.0;
  status.drops = {{"stale", 2}, {"corrupt", 1}};
  status.clients = 3;
  const std::vector<ServerMessage> server = {
      make_hello(unrealego_skeleton(), "ego3dpose fuzz"), pose, status, PongMessage{7, 99},
      ErrorMessage{ErrorCode::kClientLimit, "too many clients"}};
  std::string binary_stream, json_stream;
  for (size_t i = 0; i < server.size(); ++i) {
    const std::string b = encode_binary(server[i]);
    const std::string j = encode_json(server[i]);
    seed("server_stream", "binary_" + std::to_string(i), b);
    seed("server_stream", "json_" + std::to_string(i), j);
    if (i > 0) {  // the hello is the largest; keep the stream seeds small
      binary_stream += b;
      json_stream += j;
    }
  }
  seed("server_stream", "binary_stream", binary_stream);
  seed("server_stream", "json_stream", json_stream);
}

void frame_json_seeds() {
  data::FrameRecord frame;
  const Skeleton& skeleton = unrealego_skeleton();
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    data::JointRecord record;
    const double k = 0.05 * j;
    record.trans = {k, -k, 1.5 - k};
    record.pts3d = {Eigen::Vector3d(k, 0.2, 0.5), Eigen::Vector3d(k - 0.1, 0.2, 0.5)};
    record.pts2d = {Eigen::Vector2d(100 + j, 200), Eigen::Vector2d(90 + j, 200)};
    record.occluded = {j % 3 == 0, false};
    frame.joints[skeleton.joint(j).name] = record;
  }
  frame.joints["pelvis"] = frame.joints[skeleton.joint(0).name];
  frame.has_visibility = true;
  frame.ground_z_m = -0.02;
  frame.category = "walk";
  frame.unrealego_category = "020";
  frame.image_width = 1024;
  frame.image_height = 1024;
  frame.timestamp_ns = 33333333;
  seed("frame_json", "ours.json", data::frame_to_json(frame));
  // Real UnrealEgo files: centimetres, no visibility, fewer fields (two joints are enough for a
  // seed; the mutator finds the rest).
  seed("frame_json", "unrealego_cm.json",
       R"({"joints": {"head": {"trans": [10.5, -20.25, 150.0],
  "camera_left_pts3d": [1.5, 20.0, 30.0], "camera_right_pts3d": [-8.5, 20.0, 30.0],
  "camera_left_pts2d": [512.5, 300.25], "camera_right_pts2d": [480.0, 300.0]},
 "pelvis": {"trans": [0, 0, 100], "camera_left_pts3d": [5, 80, 40],
  "camera_right_pts3d": [-5, 80, 40], "camera_left_pts2d": [520, 700],
  "camera_right_pts2d": [500, 700]}}, "ground_z_value": 2.5})");
}

void euroc_seeds(const fs::path& source) {
  const StereoRig rig = load_rig((source / "config/rigs/glasses-kb-1024.yaml").string());
  const fs::path root = fs::path(fuzz::scratch_dir()) / "euroc_seed";
  {
    data::EurocWriter writer(root.string(), rig);
    const cv::Mat image(8, 8, CV_8UC3, cv::Scalar(10, 20, 30));
    writer.write_frame(1403636579763555584, image, image);
    writer.write_frame(1403636579813555456, image, image);
    writer.finish();
  }
  std::vector<std::string> parts;
  for (const char* cam : {"cam0", "cam1"}) {
    parts.push_back(read_text(root / "mav0" / cam / "data.csv"));
    parts.push_back(read_text(root / "mav0" / cam / "sensor.yaml"));
  }
  seed("euroc", "written_by_eurocwriter", fuzz::join_parts(parts));
  // One camera's files only (the target gives cam1 the same) with CRLF line ends and a pair
  // missing in the other camera.
  seed("euroc", "crlf_one_camera",
       fuzz::join_parts({"#timestamp [ns],filename\r\n100,100.png\r\n200, 200.png\r\n", parts[1]}));
}

// BVH seeds are hand-written, not mocap data; ".bvh.txt" keeps them apart from third-party .bvh
// takes.
void motion_seeds() {
  seed("bvh", "two_joints.bvh.txt",
       "HIERARCHY\nROOT Hips\n{\n  OFFSET 0.0 0.0 0.0\n"
       "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
       "  JOINT Spine\n  {\n    OFFSET 0.0 10.0 0.0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
       "    End Site\n    {\n      OFFSET 0.0 5.0 0.0\n    }\n  }\n}\n"
       "MOTION\nFrames: 3\nFrame Time: 0.0333333\n"
       "0 90 0 0 0 0 0 0 0\n1 90 0 10 0 0 5 0 0\n2 90 0 20 0 0 10 -5 0\n");
  seed("bvh", "position_channels.bvh.txt",
       "HIERARCHY\nROOT root\n{\n OFFSET 1 2 3\n CHANNELS 3 Xrotation Yrotation Zrotation\n"
       " JOINT arm\n {\n  OFFSET 0 1 0\n  CHANNELS 6 Xposition Yposition Zposition Xrotation "
       "Yrotation Zrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\nMOTION\nFrames: 1\n"
       "Frame Time: 0.008333\n45 0 0 0.1 0 0 0 0 90\n");
  const std::string character =
      R"({"Skeleton": {"Joints": [
 {"ID": 0, "Name": "root", "Type": "none", "Parent": -1, "AttachX": 0, "AttachY": 0, "AttachZ": 0},
 {"ID": 1, "Name": "chest", "Type": "spherical", "Parent": 0, "AttachX": 0, "AttachY": 0.24, "AttachZ": 0},
 {"ID": 2, "Name": "knee", "Type": "revolute", "Parent": 0, "AttachX": 0, "AttachY": -0.42, "AttachZ": 0.08},
 {"ID": 3, "Name": "toe", "Type": "fixed", "Parent": 2, "AttachX": 0, "AttachY": -0.4, "AttachZ": 0}]}})";
  seed("deepmimic", "clip_and_character",
       fuzz::join_parts({R"({"Loop": "wrap", "Frames": [
 [0.0625, 0, 0.85, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0.5],
 [0.0625, 0.1, 0.85, 0, 0.9238795, 0, 0.3826834, 0, 1, 0, 0, 0, 1.0]]})",
                         character}));
  seed("deepmimic", "uneven_dt",
       fuzz::join_parts({R"({"Frames": [
 [0.5, 0, 1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0],
 [1.0, 1, 1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0],
 [0.0, 3, 1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0]]})",
                         character}));
}

// Checkpoint containers with small stand-in sections (the libtorch archives are not parsed here).
void checkpoint_seeds() {
  model::CheckpointInfo info;
  info.model = model::ModelConfig::from_preset("lite");
  info.stage = "stage2";
  info.epoch = 2;
  info.step = 2740;
  info.source_revision = "0123456789ab";
  info.created_utc = "2026-12-12T12:00:00Z";
  seed("checkpoint", "lite_two_sections.ckpt",
       model::encode_checkpoint(info, {{"model", "PK\x03\x04 weights"}, {"trainer", "{}"}}));
  info.model = model::ModelConfig::from_preset("paper");
  info.model.heatmap.decoder_batchnorm = true;
  info.stage = "untrained";
  info.training_config = R"({"batch_size": 16})";
  seed("checkpoint", "paper_no_sections.ckpt", model::encode_checkpoint(info, {}));
}

// The IIO buffer (capture/iio.hpp): scan element types as drivers write them, and scans laid
// out by the kernel's rule (each element aligned to its size, the scan padded to the largest).
void iio_seeds() {
  auto scans = [](const std::string& header, size_t scan_bytes, int count, size_t extra) {
    std::string bytes = header + "\n";
    for (int k = 0; k < count; ++k) {
      for (size_t i = 0; i < scan_bytes; ++i)
        bytes.push_back(static_cast<char>((k * 37 + static_cast<int>(i) * 11) & 0xFF));
    }
    bytes.append(extra, '\x7f');  // a partial scan
    return bytes;
  };
  const std::string axes =
      "accel_x 0 le:s16/16>>0\naccel_y 1 le:s16/16>>0\naccel_z 2 le:s16/16>>0\n"
      "anglvel_x 3 le:s16/16>>0\nanglvel_y 4 le:s16/16>>0\nanglvel_z 5 le:s16/16>>0\n";
  seed("iio_scan", "bmi160.bin", scans(axes + "timestamp 7 le:s64/64>>0\n", 24, 4, 0));
  seed("iio_scan", "mpu6050_temp.bin",
       scans(axes + "temp 6 be:s16/16>>0\ntimestamp 7 le:s64/64>>0\n", 24, 3, 5));
  seed("iio_scan", "icm42600_accel.bin",
       scans("accel_x 0 be:s12/16>>4\naccel_y 1 be:s12/16>>4\naccel_z 2 be:s12/16>>4\n"
             "timestamp 4 le:s64/64>>0\n",
             16, 3, 0));
  seed("iio_scan", "repeat_u32.bin",
       scans("quat 0 le:s32/32X4>>0\nflags 1 le:u8/8>>0\n", 20, 2, 1));
  seed("iio_scan", "shared_index.bin", scans("a 0 le:s16/16>>0\nb 0 le:s16/16>>0\n", 4, 1, 0));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s <corpus dir> <source dir>\n", argv[0]);
    return 2;
  }
  fuzz::quiet_logging();
  g_corpus = argv[1];
  const fs::path source = argv[2];
  config_seeds(source);
  rig_seeds(source);
  calibration_seeds();
  mjpeg_seeds();
  wire_seeds();
  frame_json_seeds();
  euroc_seeds(source);
  motion_seeds();
  checkpoint_seeds();
  iio_seeds();
  return 0;
}
