// `ego3dpose preprocess`: runs the serving/training preprocessing on one stereo image pair and
// writes what the network sees (PNG previews, the raw float tensor, the adjusted rig).
#include <filesystem>
#include <iostream>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

#include "commands.hpp"

namespace ego3dpose::app {
namespace {

struct PreprocessArgs {
  std::string rig;
  std::string left;
  std::string right;
  std::string out;
  std::string config;
};

cv::Mat read_image(const std::string& path) {
  cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  if (image.empty()) throw std::runtime_error(path + ": cannot read the image");
  return image;
}

// Undo the normalisation for a preview: 3×S×S RGB floats -> 8-bit BGR.
cv::Mat preview(const float* chw, int size, const preproc::PreprocConfig& config) {
  cv::Mat out(size, size, CV_8UC3);
  const size_t plane = static_cast<size_t>(size) * static_cast<size_t>(size);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const size_t i = static_cast<size_t>(y) * static_cast<size_t>(size) + static_cast<size_t>(x);
      for (int c = 0; c < 3; ++c) {
        const float v =
            (chw[static_cast<size_t>(c) * plane + i] * config.std[static_cast<size_t>(c)] +
             config.mean[static_cast<size_t>(c)]) *
            255.0f;
        out.at<cv::Vec3b>(y, x)[2 - c] = cv::saturate_cast<uint8_t>(v);
      }
    }
  }
  return out;
}

void run(const PreprocessArgs& args) {
  StereoRig rig = load_rig(args.rig);
  preproc::PreprocConfig config;
  if (!args.config.empty()) {
    ConfigReader reader = ConfigReader::from_file(args.config);
    ConfigReader section = reader.child("preproc");
    config.load(section);
  }
  preproc::StereoPreprocessor pre(rig, config);
  const cv::Mat left = read_image(args.left);
  const cv::Mat right = read_image(args.right);
  std::vector<float> tensor(pre.output_floats());
  int failed_eye = -1;
  const auto status = pre.run(left, right, preproc::ChannelOrder::kBgr, tensor.data(), &failed_eye);
  if (status != preproc::Status::kOk) {
    throw std::runtime_error(
        (failed_eye == 0 ? args.left : args.right) + ": " +
        preproc::describe(status, failed_eye == 0 ? left : right, pre.view(failed_eye).plan()));
  }
  std::filesystem::create_directories(args.out);
  const std::filesystem::path out(args.out);
  const int s = config.output_size;
  for (int eye = 0; eye < 2; ++eye) {
    const auto file = (out / (eye == 0 ? "left.png" : "right.png")).string();
    std::vector<uchar> png;
    cv::imencode(
        ".png",
        preview(tensor.data() + static_cast<size_t>(eye) * pre.floats_per_view(), s, config), png);
    write_file_atomically(file, std::string(png.begin(), png.end()));
  }
  write_file_atomically(
      (out / "input.f32").string(),
      std::string(reinterpret_cast<const char*>(tensor.data()), tensor.size() * sizeof(float)));
  StereoRig adjusted;
  adjusted.name = rig.name + " (preprocessed " + std::to_string(s) + "x" + std::to_string(s) + ")";
  adjusted.left = pre.output_camera(0).clone();
  adjusted.right = pre.output_camera(1).clone();
  adjusted.T_device_from_left = rig.T_device_from_left;
  adjusted.T_device_from_right = rig.T_device_from_right;
  save_rig(adjusted, (out / "rig_preprocessed.yaml").string());
  std::cout << "wrote " << (out / "left.png").string() << ", right.png, input.f32 (2x3x" << s << "x"
            << s << " float32, RGB, normalised) and rig_preprocessed.yaml to " << args.out << "\n";
}

}  // namespace

void add_preprocess_command(CLI::App& app) {
  auto args = std::make_shared<PreprocessArgs>();
  auto* cmd = app.add_subcommand(
      "preprocess",
      "Crop, resize and normalise one stereo pair exactly as training and serving do");
  cmd->add_option("--rig", args->rig, "Rig file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--left", args->left, "Left image")->required()->check(CLI::ExistingFile);
  cmd->add_option("--right", args->right, "Right image")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--config", args->config, "Config file with a preproc section")
      ->check(CLI::ExistingFile);
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
