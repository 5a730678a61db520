#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <time.h>

#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/clock.hpp>
#include <ego3dpose/core/logging.hpp>

namespace fs = std::filesystem;

namespace ego3dpose::capture {
namespace {

class MonotonicClock final : public Clock {
 public:
  int64_t now_ns() override { return monotonic_now_ns(); }
  void sleep_until_ns(int64_t t_ns) override {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
};

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".pgm" ||
         ext == ".ppm" || ext == ".tif" || ext == ".tiff";
}

// "frame2" before "frame10": digit runs compare as numbers.
bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0;
  size_t j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      size_t ie = i;
      size_t je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie])))
        ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je])))
        ++je;
      std::string na = a.substr(i, ie - i);
      std::string nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

std::map<std::string, std::string> images_in(const fs::path& dir) {
  std::map<std::string, std::string> out;  // file name → path
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && is_image(entry.path())) {
      out[entry.path().filename().string()] = entry.path().string();
    }
  }
  return out;
}

}  // namespace

Clock& monotonic_clock() {
  static MonotonicClock clock;
  return clock;
}

// --- Pacer

Pacer::Pacer(Clock& clock, Options options) : clock_(clock), options_(options) {
  if (options_.mode == Mode::kFixedRate && options_.rate_hz <= 0) {
    throw std::invalid_argument("Pacer: a fixed rate must be positive");
  }
  if (options_.mode == Mode::kRecorded && options_.speed <= 0) {
    throw std::invalid_argument("Pacer: speed must be positive");
  }
}

int64_t Pacer::schedule(int64_t recorded_ns) {
  const int64_t now = clock_.now_ns();
  if (options_.mode == Mode::kAsFastAsPossible) return now;
  if (options_.mode == Mode::kRecorded && anchored_ && recorded_ns < last_recorded_ns_) {
    anchored_ = false;  // the recording went back (a loop): a new timeline
  }
  if (!anchored_) {
    anchored_ = true;
    anchor_clock_ns_ = now;
    anchor_recorded_ns_ = recorded_ns;
    index_ = 0;
  }
  last_recorded_ns_ = recorded_ns;
  int64_t due;
  if (options_.mode == Mode::kFixedRate) {
    due = anchor_clock_ns_ +
          static_cast<int64_t>(static_cast<double>(index_) * 1e9 / options_.rate_hz);
  } else {
    due = anchor_clock_ns_ +
          static_cast<int64_t>(static_cast<double>(recorded_ns - anchor_recorded_ns_) /
                               options_.speed);
  }
  ++index_;
  if (now - due > options_.max_lag_ns) {
    // Far behind (the consumer stalled): restart the timeline here instead of a burst.
    anchor_clock_ns_ = now;
    anchor_recorded_ns_ = recorded_ns;
    index_ = 1;
    due = now;
  }
  return due;
}

bool Pacer::wait(int64_t due_ns, int64_t deadline_ns) {
  if (due_ns > deadline_ns) {
    clock_.sleep_until_ns(deadline_ns);
    return false;
  }
  clock_.sleep_until_ns(due_ns);
  return true;
}

// --- folders

std::vector<StereoFilePair> find_stereo_pairs(const std::string& folder,
                                              std::vector<std::string>* unpaired) {
  const fs::path root(folder);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    throw std::runtime_error("replay folder '" + folder + "' does not exist or is not a folder");
  }
  std::vector<std::pair<std::string, StereoFilePair>> keyed;
  std::vector<std::string> lonely;
  if (fs::is_directory(root / "left", ec) && fs::is_directory(root / "right", ec)) {
    const auto left = images_in(root / "left");
    const auto right = images_in(root / "right");
    for (const auto& [name, path] : left) {
      auto it = right.find(name);
      if (it == right.end()) {
        lonely.push_back(path);
      } else {
        keyed.push_back({name, {path, it->second}});
      }
    }
    for (const auto& [name, path] : right) {
      if (!left.count(name)) lonely.push_back(path);
    }
  } else {
    std::map<std::string, StereoFilePair> by_stem;
    for (const auto& [name, path] : images_in(root)) {
      const std::string stem = fs::path(name).stem().string();
      for (const char* tag : {"_left", "_right"}) {
        const std::string t(tag);
        if (stem.size() > t.size() && stem.compare(stem.size() - t.size(), t.size(), t) == 0) {
          StereoFilePair& p = by_stem[stem.substr(0, stem.size() - t.size())];
          (t == "_left" ? p.left : p.right) = path;
        }
      }
    }
    for (auto& [stem, p] : by_stem) {
      if (p.left.empty() || p.right.empty()) {
        lonely.push_back(p.left.empty() ? p.right : p.left);
      } else {
        keyed.push_back({stem, p});
      }
    }
  }
  std::sort(keyed.begin(), keyed.end(),
            [](const auto& a, const auto& b) { return natural_less(a.first, b.first); });
  std::vector<StereoFilePair> pairs;
  for (auto& [key, p] : keyed)
    pairs.push_back(std::move(p));
  if (unpaired) *unpaired = std::move(lonely);
  return pairs;
}

// --- FolderReplaySource

namespace {
Pacer::Options pacer_options(const FolderReplaySource::Options& options) {
  Pacer::Options o;
  if (!options.recorded_ns.empty() && options.speed > 0) {
    o.mode = Pacer::Mode::kRecorded;
    o.speed = options.speed;
  } else {
    o.mode = options.rate_hz > 0 ? Pacer::Mode::kFixedRate : Pacer::Mode::kAsFastAsPossible;
    o.rate_hz = options.rate_hz > 0 ? options.rate_hz : 30.0;
  }
  return o;
}
}  // namespace

FolderReplaySource::FolderReplaySource(Options options, Clock& clock)
    : options_(std::move(options)), pacer_(clock, pacer_options(options_)) {}

FolderReplaySource::~FolderReplaySource() {
  stop();
}

std::string FolderReplaySource::describe() const {
  std::string pace = options_.rate_hz > 0 ? fmt::format("{:g} fps", options_.rate_hz)
                                          : std::string("as fast as possible");
  if (!options_.recorded_ns.empty() && options_.speed > 0) {
    pace = fmt::format("recorded timing x{:g}", options_.speed);
  }
  return fmt::format("{} '{}' ({} pairs, {}{})", options_.kind, options_.folder, pairs_.size(),
                     pace, options_.loop ? ", looping" : "");
}

DropCounters FolderReplaySource::counters() const {
  DropCounters d;
  d.delivered = counts_[0].load(std::memory_order_relaxed);
  d.corrupt = counts_[1].load(std::memory_order_relaxed);
  d.wrong_size = counts_[2].load(std::memory_order_relaxed);
  return d;
}

StartResult FolderReplaySource::start() {
  std::vector<std::string> unpaired;
  if (!options_.pairs.empty()) {
    pairs_ = options_.pairs;
  } else {
    try {
      pairs_ = find_stereo_pairs(options_.folder, &unpaired);
    } catch (const std::exception& e) {
      return {false, e.what()};
    }
  }
  if (!options_.recorded_ns.empty() && options_.recorded_ns.size() != pairs_.size()) {
    return {false, fmt::format("{} '{}': {} recorded timestamps for {} pairs", options_.kind,
                               options_.folder, options_.recorded_ns.size(), pairs_.size())};
  }
  if (pairs_.empty()) {
    return {false, "no stereo image pairs in '" + options_.folder +
                       "' (expected left/ and right/ subfolders with the same file names, or "
                       "<name>_left.<ext> and <name>_right.<ext> files)"};
  }
  auto logger = log::get("capture");
  if (!unpaired.empty()) {
    logger->warn("replay folder '{}': {} images without a partner are skipped (first: {})",
                 options_.folder, unpaired.size(), unpaired.front());
  }
  // The first readable pair fixes the frame size.
  cv::Mat first;
  for (const StereoFilePair& p : pairs_) {
    first = cv::imread(p.left, cv::IMREAD_COLOR);
    if (!first.empty()) break;
  }
  if (first.empty()) return {false, "no readable image in '" + options_.folder + "'"};
  const int count = 2 * (options_.frames_in_flight + 1);
  pool_ = std::make_unique<FramePool>(count, first.cols, first.rows, CV_8UC3);
  index_ = 0;
  scheduled_ = false;
  pacer_.reset();
  started_ = true;
  logger->info("replaying {}", describe());
  return {};
}

void FolderReplaySource::stop() {
  started_ = false;
}

bool FolderReplaySource::load_into(const std::string& path, cv::Mat& out, cv::Mat& scratch) {
  // imread allocates its own image; reading files is not the zero-allocation live path.
  scratch = cv::imread(path, cv::IMREAD_COLOR);
  auto logger = log::get("capture");
  if (scratch.empty()) {
    counts_[1].fetch_add(1, std::memory_order_relaxed);
    logger->warn("replay: cannot read image '{}'; pair skipped", path);
    return false;
  }
  if (scratch.size() != out.size()) {
    counts_[2].fetch_add(1, std::memory_order_relaxed);
    logger->warn("replay: '{}' is {}x{}, the sequence is {}x{}; pair skipped", path, scratch.cols,
                 scratch.rows, out.cols, out.rows);
    return false;
  }
  scratch.copyTo(out);
  return true;
}

NextResult FolderReplaySource::next(std::chrono::nanoseconds timeout) {
  if (!started_) return {FrameStatus::kError, {}, "replay source not started"};
  Clock& clock = pacer_.clock();
  const int64_t deadline = clock.now_ns() + timeout.count();
  for (;;) {
    if (index_ >= pairs_.size()) {
      if (!options_.loop) return {FrameStatus::kEndOfStream, {}, {}};
      index_ = 0;
      pacer_.reset();
    }
    if (!scheduled_) {
      due_ns_ = pacer_.schedule(options_.recorded_ns.empty() ? 0 : options_.recorded_ns[index_]);
      scheduled_ = true;
    }
    if (!pacer_.wait(due_ns_, deadline)) return {};
    scheduled_ = false;
    const StereoFilePair& pair = pairs_[index_++];
    PoolLease left = pool_->acquire();
    PoolLease right = pool_->acquire();
    if (!left || !right) {
      return {FrameStatus::kError,
              {},
              "replay: every frame buffer is held by consumers (more than frames_in_flight)"};
    }
    if (!load_into(pair.left, left.image(), scratch_) ||
        !load_into(pair.right, right.image(), scratch_)) {
      continue;
    }
    NextResult result;
    result.status = FrameStatus::kOk;
    StereoFrame& f = result.frame;
    f.left = left.image();
    f.right = right.image();
    f.leases = {std::move(left), std::move(right)};
    f.timestamp_ns = due_ns_;
    f.eye_timestamp_ns = {due_ns_, due_ns_};
    if (!options_.recorded_ns.empty()) f.recorded_ns = options_.recorded_ns[index_ - 1];
    const auto seq = static_cast<uint32_t>(index_ - 1);
    f.eye_sequence = {seq, seq};
    f.sequence = sequence_++;
    counts_[0].fetch_add(1, std::memory_order_relaxed);
    return result;
  }
}

}  // namespace ego3dpose::capture
