// `ego3dpose calibrate`: a rig file for your own stereo fisheye cameras (docs/own-headset.md).
//   calibrate board  --out board.png      the printable target
//   calibrate live   --config FILE        views captured from the daemon's cameras, then a rig
//   calibrate images --images DIR         a rig from stereo pairs in DIR/left, DIR/right
//   calibrate render --rig FILE --out DIR views of the target rendered through a known rig
#include <csignal>
#include <filesystem>
#include <iostream>
#include <limits>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/calib/report.hpp>
#include <ego3dpose/calib/stereo_calibration.hpp>
#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/sim/planar_target.hpp>

#include "app_config.hpp"
#include "commands.hpp"
#include "sources.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;

struct TargetArgs {
  std::string kind = "checkerboard";
  std::string squares = "9x6";
  double square_mm = 30.0;
  double marker_mm = 22.0;
  std::string dictionary = "DICT_4X4_50";

  calib::CalibrationTarget target() const {
    calib::TargetSpec spec;
    spec.kind = calib::parse_target_kind(kind);
    const auto x = squares.find('x');
    try {
      if (x == std::string::npos) throw std::invalid_argument("no x");
      spec.columns = std::stoi(squares.substr(0, x));
      spec.rows = std::stoi(squares.substr(x + 1));
    } catch (const std::exception&) {
      throw std::invalid_argument("--squares '" + squares +
                                  "': expected COLUMNSxROWS, e.g. 9x6 (squares, not corners)");
    }
    spec.square_m = square_mm * 1e-3;
    spec.marker_m = marker_mm * 1e-3;
    spec.dictionary = dictionary;
    return calib::CalibrationTarget(spec);
  }
};

void add_target_options(CLI::App* cmd, TargetArgs& t) {
  cmd->add_option("--target", t.kind, "checkerboard or charuco")->capture_default_str();
  cmd->add_option("--squares", t.squares, "Squares across x down (not inner corners)")
      ->capture_default_str();
  cmd->add_option("--square-mm", t.square_mm, "Side of one square as printed (measure it)")
      ->capture_default_str();
  cmd->add_option("--marker-mm", t.marker_mm, "ChArUco: side of one marker as printed")
      ->capture_default_str();
  cmd->add_option("--dictionary", t.dictionary, "ChArUco: OpenCV's ArUco dictionary")
      ->capture_default_str();
}

struct SolveArgs {
  std::string out;
  std::string name;
  double pitch_deg = 45.0;
  std::string report;
  calib::StereoCalibrationOptions options;
};

void add_solve_options(CLI::App* cmd, SolveArgs& s) {
  cmd->add_option("--out", s.out, "Rig file to write (config/rigs/*.yaml)")->required();
  cmd->add_option("--name", s.name, "The rig's name (default: the file's stem)");
  cmd->add_option("--pitch-deg", s.pitch_deg,
                  "How far the cameras look down from straight ahead (sets the device frame)")
      ->capture_default_str();
  cmd->add_option("--report", s.report, "Report picture to write (PNG; default: beside --out)");
  cmd->add_option("--min-views", s.options.min_stereo_views,
                  "Fewest views with the target in both images")
      ->capture_default_str();
  cmd->add_option("--max-view-rms", s.options.max_view_rms_px,
                  "Reject views whose RMS error exceeds this (px) and 3x the median")
      ->capture_default_str();
}

// The images' stereo pairs; every image of a camera must have one size.
struct LoadedViews {
  std::vector<calib::StereoView> views;
  std::vector<cv::Mat> left;
  std::vector<cv::Mat> right;
};

LoadedViews load_views(const std::string& folder, const calib::CalibrationTarget& target) {
  std::vector<std::string> unpaired;
  const auto pairs = capture::find_stereo_pairs(folder, &unpaired);
  if (!unpaired.empty()) {
    throw std::runtime_error(fmt::format(
        "calibrate: {} has no partner image in the other camera's folder (every left image "
        "needs a right image of the same name)",
        unpaired.front()));
  }
  if (pairs.empty()) {
    throw std::runtime_error("calibrate: no stereo pairs in " + folder +
                             " (expected left/ and right/ with the same file names)");
  }
  LoadedViews out;
  for (const auto& pair : pairs) {
    cv::Mat images[2];
    for (int c = 0; c < 2; ++c) {
      const std::string& path = c == 0 ? pair.left : pair.right;
      images[c] = cv::imread(path, cv::IMREAD_GRAYSCALE);
      if (images[c].empty()) throw std::runtime_error("calibrate: cannot read image " + path);
      const auto& first = c == 0 ? out.left : out.right;
      if (!first.empty() && images[c].size() != first.front().size()) {
        throw std::runtime_error(fmt::format(
            "calibrate: {} is {}x{} but the {} camera's first image is {}x{}; every image of a "
            "camera must have the size it is calibrated at",
            path, images[c].cols, images[c].rows, c == 0 ? "left" : "right", first.front().cols,
            first.front().rows));
      }
    }
    out.views.push_back({fs::path(pair.left).filename().string(), target.detect(images[0]),
                         target.detect(images[1])});
    out.left.push_back(images[0]);
    out.right.push_back(images[1]);
    std::cout << fmt::format("{}: {} / {} corners\n", out.views.back().name,
                             out.views.back().left.size(), out.views.back().right.size())
              << std::flush;
  }
  return out;
}

// The report's background for one camera: its image that shows the most corners.
cv::Mat fullest_view(const LoadedViews& loaded, bool left) {
  size_t best = 0;
  for (size_t i = 0; i < loaded.views.size(); ++i) {
    const auto& o = left ? loaded.views[i].left : loaded.views[i].right;
    const auto& b = left ? loaded.views[best].left : loaded.views[best].right;
    if (o.size() > b.size()) best = i;
  }
  return (left ? loaded.left : loaded.right)[best];
}

void solve_and_write(const calib::CalibrationTarget& target, const LoadedViews& loaded,
                     const SolveArgs& args) {
  const calib::CameraImageInfo left = calib::estimate_image_circle(loaded.left);
  const calib::CameraImageInfo right = calib::estimate_image_circle(loaded.right);
  std::cout << fmt::format(
      "image circles: left r {:.1f} px at ({:.1f}, {:.1f}), right r {:.1f} "
      "px at ({:.1f}, {:.1f}) (0: no black surround)\n",
      left.circle_radius, left.circle_centre.x(), left.circle_centre.y(), right.circle_radius,
      right.circle_centre.x(), right.circle_centre.y());
  const calib::StereoCalibration result =
      calib::calibrate_stereo(target, loaded.views, left, right, args.options);
  std::cout << calib::calibration_summary(result);
  const std::string name = args.name.empty() ? fs::path(args.out).stem().string() : args.name;
  save_rig(calib::rig_from_calibration(result, name, args.pitch_deg), args.out);
  const std::string report =
      args.report.empty() ? (fs::path(args.out).replace_extension("").string() + "-report.png")
                          : args.report;
  const cv::Mat picture = calib::draw_calibration_report(
      target, loaded.views, result, fullest_view(loaded, true), fullest_view(loaded, false));
  const std::string temp = report + ".tmp.png";
  if (!cv::imwrite(temp, picture)) throw std::runtime_error("calibrate: cannot write " + report);
  fs::rename(temp, report);
  std::cout << fmt::format("wrote {} (RMS {:.3f} px) and the report {}\n", args.out, result.rms_px,
                           report);
  // A report worth a second look: say so rather than leave the reader to judge the numbers.
  if (result.rms_px > 1.0) {
    std::cout << "warning: an RMS above 1 px usually means a mis-measured square size, motion "
                 "blur or a target that is not flat\n";
  }
}

void write_image_atomically(const std::string& path, const cv::Mat& image) {
  const std::string temp = path + ".tmp" + fs::path(path).extension().string();
  if (!cv::imwrite(temp, image)) throw std::runtime_error("calibrate: cannot write " + path);
  fs::rename(temp, path);
}

// --- live ---------------------------------------------------------------------------------

struct LiveArgs {
  std::string config = "config/ego3dpose.yaml";
  std::optional<std::string> source;
  std::string save;
  int views = 25;
  double seconds = 0.0;
  double min_interval_s = 0.5;
};

volatile std::sig_atomic_t g_interrupted = 0;

// Captures views where the target shows in both images and adds coverage, saving each pair
// into save/left, save/right; the coverage maps are printed as views come in.
void capture_live(const LiveArgs& args, const calib::CalibrationTarget& target) {
  ConfigReader::Overrides overrides;
  if (args.source) overrides.emplace_back("capture.source", *args.source);
  const AppConfig config = load_app_config(args.config, overrides);
  SourceSetup setup = make_source(config, capture::real_syscalls());
  const auto started = setup.source->start();
  if (!started.ok) throw std::runtime_error(setup.source->describe() + ": " + started.message);
  fs::create_directories(fs::path(args.save) / "left");
  fs::create_directories(fs::path(args.save) / "right");
  std::cout << "capturing from " << setup.source->describe() << "; move the target through both "
            << "cameras' views (Ctrl-C ends capture)\n";
  g_interrupted = 0;
  std::signal(SIGINT, [](int) { g_interrupted = 1; });

  std::optional<calib::CoverageMap> left_map, right_map;
  int accepted = 0;
  int64_t last_accepted_ns = std::numeric_limits<int64_t>::min() / 2;
  auto consider = [&](const cv::Mat& left, const cv::Mat& right, int64_t timestamp_ns) {
    if (accepted >= args.views ||
        timestamp_ns - last_accepted_ns < static_cast<int64_t>(args.min_interval_s * 1e9)) {
      return;
    }
    const calib::TargetObservation l = target.detect(left);
    const calib::TargetObservation r = target.detect(right);
    if (l.size() == 0 || r.size() == 0) return;
    // A view is worth keeping when it puts corners where there were none.
    if (left_map->would_add(l) + right_map->would_add(r) < 3) return;
    left_map->add(l);
    right_map->add(r);
    const std::string file = fmt::format("{:04d}.png", accepted);
    write_image_atomically((fs::path(args.save) / "left" / file).string(), left);
    write_image_atomically((fs::path(args.save) / "right" / file).string(), right);
    ++accepted;
    last_accepted_ns = timestamp_ns;
    std::cout << fmt::format("view {}/{}: {} + {} corners\n", accepted, args.views, l.size(),
                             r.size())
              << calib::coverage_text(*left_map, *right_map) << std::flush;
  };
  // The first frames give the image circles the coverage maps are drawn over; they are
  // considered as views once the maps exist.
  struct Pending {
    cv::Mat left, right;
    int64_t timestamp_ns;
  };
  std::vector<Pending> pending;
  auto start_maps = [&] {
    std::vector<cv::Mat> lefts, rights;
    for (const auto& p : pending) {
      lefts.push_back(p.left);
      rights.push_back(p.right);
    }
    left_map.emplace(calib::estimate_image_circle(lefts));
    right_map.emplace(calib::estimate_image_circle(rights));
    for (const auto& p : pending)
      consider(p.left, p.right, p.timestamp_ns);
    pending.clear();
  };
  constexpr size_t kCircleFrames = 10;
  const int64_t start_ns = pipeline::monotonic_now_ns();
  const int64_t limit_ns = args.seconds > 0 ? static_cast<int64_t>(args.seconds * 1e9) : 0;
  while (!g_interrupted && accepted < args.views &&
         (limit_ns == 0 || pipeline::monotonic_now_ns() - start_ns < limit_ns)) {
    capture::NextResult r = setup.source->next(std::chrono::milliseconds(200));
    if (r.status == capture::FrameStatus::kEndOfStream) break;
    if (r.status == capture::FrameStatus::kError) {
      throw std::runtime_error(setup.source->describe() + ": " + r.message);
    }
    if (r.status != capture::FrameStatus::kOk) continue;
    cv::Mat left, right;
    cv::cvtColor(r.frame.left, left, cv::COLOR_BGR2GRAY);
    cv::cvtColor(r.frame.right, right, cv::COLOR_BGR2GRAY);
    if (left_map) {
      consider(left, right, r.frame.timestamp_ns);
      continue;
    }
    pending.push_back({left, right, r.frame.timestamp_ns});
    if (pending.size() >= kCircleFrames) start_maps();
  }
  if (!left_map && !pending.empty()) start_maps();
  std::signal(SIGINT, SIG_DFL);
  setup.source->stop();
  std::cout << fmt::format("captured {} views into {}\n", accepted, args.save);
}

// --- render ---------------------------------------------------------------------------------

struct RenderArgs {
  std::string rig;
  std::string out;
  int views = 30;
  uint64_t seed = 1;
  double max_angle_deg = 80.0;
  double min_distance_m = 0.25;
  double max_distance_m = 0.5;
  double noise = 1.5;
};

void render_views(const RenderArgs& args, const calib::CalibrationTarget& target) {
  const StereoRig rig = load_rig(args.rig);
  constexpr int kPixelsPerSquare = 48;
  const sim::PlanarTarget planar = sim::printed_target(target.draw(kPixelsPerSquare, 1),
                                                       target.spec().square_m, kPixelsPerSquare, 1);
  sim::TargetPoseRange range;
  range.max_angle_rad = args.max_angle_deg * M_PI / 180.0;
  range.min_distance_m = args.min_distance_m;
  range.max_distance_m = args.max_distance_m;
  const auto poses =
      sim::random_target_poses(args.views, target.width_m(), target.height_m(), range, args.seed);
  fs::create_directories(fs::path(args.out) / "left");
  fs::create_directories(fs::path(args.out) / "right");
  for (size_t i = 0; i < poses.size(); ++i) {
    sim::PlanarRenderOptions options;
    options.noise_std = args.noise;
    options.seed = args.seed * 100000 + 2 * i;
    const auto images = sim::render_planar_target_stereo(rig, poses[i], planar, options);
    const std::string file = fmt::format("{:04d}.png", i);
    write_image_atomically((fs::path(args.out) / "left" / file).string(), images[0]);
    write_image_atomically((fs::path(args.out) / "right" / file).string(), images[1]);
  }
  std::cout << fmt::format("rendered {} stereo views of the {} through {} into {}\n", poses.size(),
                           target.describe(), args.rig, args.out);
}

}  // namespace

void add_calibrate_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("calibrate", "Calibrate your own stereo fisheye rig");
  cmd->require_subcommand(1);

  auto board_target = std::make_shared<TargetArgs>();
  auto board_out = std::make_shared<std::string>();
  auto dpi = std::make_shared<double>(300.0);
  auto* board = cmd->add_subcommand("board", "Write the calibration target to print");
  add_target_options(board, *board_target);
  board->add_option("--out", *board_out, "PNG to write")->required();
  board->add_option("--dpi", *dpi, "Printer resolution")->capture_default_str();
  board->callback([board_target, board_out, dpi] {
    const calib::CalibrationTarget target = board_target->target();
    const int pixels_per_square =
        static_cast<int>(std::lround(target.spec().square_m / 0.0254 * *dpi));
    const cv::Mat image = target.draw(pixels_per_square, 1);
    write_image_atomically(*board_out, image);
    std::cout << fmt::format(
        "wrote {}: {}, {:.0f} x {:.0f} mm with its margin at {} dpi; print at 100 % scale, glue "
        "it flat and measure a square to check --square-mm\n",
        *board_out, target.describe(), image.cols * 25.4 / *dpi, image.rows * 25.4 / *dpi, *dpi);
  });

  auto images_target = std::make_shared<TargetArgs>();
  auto images_solve = std::make_shared<SolveArgs>();
  auto images_dir = std::make_shared<std::string>();
  auto* images = cmd->add_subcommand("images", "Calibrate from stereo pairs in a folder");
  add_target_options(images, *images_target);
  add_solve_options(images, *images_solve);
  images->add_option("--images", *images_dir, "Folder with left/ and right/ (same file names)")
      ->required()
      ->check(CLI::ExistingDirectory);
  images->callback([images_target, images_solve, images_dir] {
    const calib::CalibrationTarget target = images_target->target();
    solve_and_write(target, load_views(*images_dir, target), *images_solve);
  });

  auto live_target = std::make_shared<TargetArgs>();
  auto live_solve = std::make_shared<SolveArgs>();
  auto live = std::make_shared<LiveArgs>();
  auto* live_cmd = cmd->add_subcommand("live",
                                       "Capture views from the daemon's cameras, then "
                                       "calibrate");
  add_target_options(live_cmd, *live_target);
  add_solve_options(live_cmd, *live_solve);
  live_cmd->add_option("--config", live->config, "Daemon config (its capture section)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  live_cmd->add_option("--source", live->source, "Override capture.source");
  live_cmd->add_option("--save", live->save, "Folder the captured pairs are kept in")->required();
  live_cmd->add_option("--views", live->views, "Views to capture")->capture_default_str();
  live_cmd->add_option("--seconds", live->seconds, "Stop capturing after this long (0: no limit)");
  live_cmd->add_option("--interval", live->min_interval_s, "Seconds between captured views")
      ->capture_default_str();
  live_cmd->callback([live_target, live_solve, live] {
    const calib::CalibrationTarget target = live_target->target();
    capture_live(*live, target);
    solve_and_write(target, load_views(live->save, target), *live_solve);
  });

  auto render_target = std::make_shared<TargetArgs>();
  auto render = std::make_shared<RenderArgs>();
  auto* render_cmd = cmd->add_subcommand(
      "render", "Render views of the target through a known rig (try calibration without cameras)");
  add_target_options(render_cmd, *render_target);
  render_cmd->add_option("--rig", render->rig, "Rig file to render through")
      ->required()
      ->check(CLI::ExistingFile);
  render_cmd->add_option("--out", render->out, "Folder to write left/ and right/ into")->required();
  render_cmd->add_option("--views", render->views, "Stereo views")->capture_default_str();
  render_cmd->add_option("--seed", render->seed, "Random seed of the target's poses")
      ->capture_default_str();
  render_cmd
      ->add_option("--max-angle-deg", render->max_angle_deg,
                   "Target centres up to this far off the left camera's axis")
      ->capture_default_str();
  render_cmd->add_option("--min-distance", render->min_distance_m, "Nearest target (m)")
      ->capture_default_str();
  render_cmd->add_option("--max-distance", render->max_distance_m, "Farthest target (m)")
      ->capture_default_str();
  render_cmd->add_option("--noise", render->noise, "Pixel noise (0..255 scale)")
      ->capture_default_str();
  render_cmd->callback([render_target, render] { render_views(*render, render_target->target()); });
}

}  // namespace ego3dpose::app
