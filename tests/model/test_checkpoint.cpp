// Checkpoint files: save → load gives identical outputs and metadata; truncated, foreign,
// newer-version and corrupted files give a clear CheckpointError; torchvision weight files load.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include <ego3dpose/model/nn/checkpoint.hpp>

#include "model/model_test_util.hpp"

namespace ego3dpose::model {
namespace {

namespace fs = std::filesystem;

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ego3dpose_ckpt_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  void save_load_round_trip(bool decoder_batchnorm);
  fs::path dir_;
};

std::string read_all(const std::string& p) {
  std::ifstream in(p, std::ios::binary | std::ios::ate);
  std::string data(static_cast<size_t>(in.tellg()), '\0');
  in.seekg(0);
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  return data;
}
void write_all(const std::string& p, const std::string& data) {
  std::ofstream out(p, std::ios::binary);
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
}

Ego3DPoseNet trained_a_little(const ModelConfig& config) {
  torch::manual_seed(5);
  Ego3DPoseNet net(config);
  test_util::randomise_pose_output(net->autoencoder);
  net->train();
  // A train-mode pass changes the BatchNorm running statistics, so buffers must round-trip too.
  (void)net->forward(torch::randn({4, 3, 64, 64}), torch::randn({4, 3, 64, 64}), true);
  net->eval();
  return net;
}

TEST_F(CheckpointTest, SaveLoadGivesIdenticalOutputsAndMetadata) {
  for (const bool decoder_batchnorm : {false, true}) {
    SCOPED_TRACE(decoder_batchnorm ? "decoder_batchnorm" : "reference decoder");
    save_load_round_trip(decoder_batchnorm);
  }
}

void CheckpointTest::save_load_round_trip(bool decoder_batchnorm) {
  ModelConfig config = test_util::tiny_config(Variant::kFull);
  config.normalisation.pose_unit_m = 0.01;
  config.heatmap.decoder_batchnorm = decoder_batchnorm;
  Ego3DPoseNet net = trained_a_little(config);
  // The stage-2 standardisation is saved and loaded with the weights.
  net->autoencoder->set_pose_statistics(torch::randn({16, 3}), torch::rand({16, 3}) + 0.5);
  CheckpointInfo info;
  info.stage = "stage2";
  info.epoch = 3;
  info.step = 42;
  info.training_config = R"({"batch_size": 16})";
  save_model(path("model.ckpt"), info, net);

  CheckpointInfo loaded_info;
  Ego3DPoseNet loaded = load_model(path("model.ckpt"), &loaded_info);
  loaded->eval();
  EXPECT_EQ(loaded_info.model.to_json(), config.to_json());
  EXPECT_EQ(loaded_info.model.variant, Variant::kFull);
  EXPECT_EQ(loaded_info.model.joint_set, "unrealego");
  EXPECT_EQ(loaded_info.stage, "stage2");
  EXPECT_EQ(loaded_info.epoch, 3);
  EXPECT_EQ(loaded_info.step, 42);
  EXPECT_EQ(loaded_info.training_config, info.training_config);
  EXPECT_FALSE(loaded_info.source_revision.empty());
  EXPECT_FALSE(loaded_info.created_utc.empty());

  torch::NoGradGuard no_grad;
  torch::manual_seed(9);
  torch::Tensor l = torch::randn({2, 3, 64, 64});
  torch::Tensor r = torch::randn({2, 3, 64, 64});
  Ego3DPoseOutput a = net->forward(l, r, true);
  Ego3DPoseOutput b = loaded->forward(l, r, true);
  EXPECT_TRUE(torch::equal(a.stage2.pose, b.stage2.pose));
  EXPECT_TRUE(torch::equal(a.stage2.limb_rot, b.stage2.limb_rot));
  EXPECT_TRUE(torch::equal(a.pe_heatmaps, b.pe_heatmaps));
  EXPECT_TRUE(torch::equal(a.stage2.reconstruction, b.stage2.reconstruction));
  // And it is not trivially equal: another initialisation differs.
  torch::manual_seed(77);
  Ego3DPoseNet other(config);
  other->eval();
  EXPECT_FALSE(torch::equal(other->forward(l, r).stage2.pose, a.stage2.pose));
}

TEST_F(CheckpointTest, ExtraSectionsRoundTrip) {
  Ego3DPoseNet net = trained_a_little(test_util::tiny_config(Variant::kBaseline));
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(1e-3));
  net->train();
  auto out = net->forward(torch::randn({2, 3, 64, 64}), torch::randn({2, 3, 64, 64}));
  out.stage2.pose.pow(2).mean().backward();
  adam.step();
  CheckpointInfo info;
  info.model = net->config;
  info.stage = "stage1";
  write_checkpoint(path("resume.ckpt"), info,
                   {{"model", serialize_module(*net)}, {"optimizer", serialize_optimizer(adam)}});
  CheckpointFile file = read_checkpoint(path("resume.ckpt"));
  ASSERT_EQ(file.sections.count("optimizer"), 1U);
  torch::optim::Adam adam2(net->parameters(), torch::optim::AdamOptions(1e-3));
  deserialize_optimizer(adam2, file.sections.at("optimizer"), "resume.ckpt");
  const auto& s1 = static_cast<const torch::optim::AdamParamState&>(
      *adam.state().at(c10::guts::to_string(net->parameters()[0].unsafeGetTensorImpl())));
  const auto& s2 = static_cast<const torch::optim::AdamParamState&>(
      *adam2.state().at(c10::guts::to_string(net->parameters()[0].unsafeGetTensorImpl())));
  EXPECT_TRUE(torch::equal(s1.exp_avg(), s2.exp_avg()));
  EXPECT_EQ(s1.step(), s2.step());
}

void expect_error_containing(const std::string& p, const std::string& text) {
  try {
    (void)load_model(p);
    ADD_FAILURE() << "no error for " << p;
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

TEST_F(CheckpointTest, TruncatedFileGivesClearError) {
  Ego3DPoseNet net = trained_a_little(test_util::tiny_config());
  save_model(path("full.ckpt"), CheckpointInfo{}, net);
  const std::string data = read_all(path("full.ckpt"));
  write_all(path("cut.ckpt"), data.substr(0, data.size() - 1000));
  expect_error_containing(path("cut.ckpt"), "truncated");
  write_all(path("cut_header.ckpt"), data.substr(0, 40));
  expect_error_containing(path("cut_header.ckpt"), "truncated");
}

TEST_F(CheckpointTest, ForeignFileGivesClearError) {
  write_all(path("foreign.pt"), "PK\x03\x04 this is a zip or anything else, not ours");
  expect_error_containing(path("foreign.pt"), "not an ego3dpose checkpoint");
  write_all(path("empty.ckpt"), "");
  expect_error_containing(path("empty.ckpt"), "not an ego3dpose checkpoint");
  expect_error_containing(path("missing.ckpt"), "cannot open");
}

TEST_F(CheckpointTest, NewerVersionAndCorruptionGiveClearErrors) {
  Ego3DPoseNet net = trained_a_little(test_util::tiny_config());
  save_model(path("full.ckpt"), CheckpointInfo{}, net);
  std::string data = read_all(path("full.ckpt"));
  std::string newer = data;
  newer[16] = static_cast<char>(kCheckpointVersion + 1);
  write_all(path("newer.ckpt"), newer);
  expect_error_containing(path("newer.ckpt"), "version 2 is not supported");
  std::string corrupt = data;
  corrupt[corrupt.size() - 5000] = static_cast<char>(corrupt[corrupt.size() - 5000] ^ 0x55);
  write_all(path("corrupt.ckpt"), corrupt);
  expect_error_containing(path("corrupt.ckpt"), "checksum");
}

TEST_F(CheckpointTest, WeightsOfAnotherArchitectureAreRejected) {
  Ego3DPoseNet net = trained_a_little(test_util::tiny_config());
  ModelConfig wider = test_util::tiny_config();
  wider.autoencoder.latent = 24;
  Ego3DPoseNet other(wider);
  try {
    deserialize_module(*other, serialize_module(*net), "x.ckpt");
    ADD_FAILURE() << "loaded mismatched weights";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("shape"), std::string::npos) << e.what();
  }
}

// The archive a checkpoint written before the stage-2 standardisation holds: every tensor of
// `net` except those whose name ends in one of `left_out`.
std::string archive_without(const torch::nn::Module& net,
                            const std::vector<std::string>& left_out) {
  const auto dropped = [&](const std::string& key) {
    for (const std::string& name : left_out) {
      if (key.size() >= name.size() &&
          key.compare(key.size() - name.size(), name.size(), name) == 0)
        return true;
    }
    return false;
  };
  torch::serialize::OutputArchive archive;
  for (const auto& p : net.named_parameters(true)) {
    if (!dropped(p.key())) archive.write(p.key(), p.value(), false);
  }
  for (const auto& b : net.named_buffers(true)) {
    if (!dropped(b.key())) archive.write(b.key(), b.value(), true);
  }
  std::ostringstream stream(std::ios::binary);
  archive.save_to(stream);
  return stream.str();
}

TEST_F(CheckpointTest, CheckpointsWithoutPoseStatisticsLoadAsTheIdentity) {
  Ego3DPoseNet old = trained_a_little(test_util::tiny_config());
  const std::string bytes = archive_without(
      *old, {std::string(".") + kPoseMeanBuffer, std::string(".") + kPoseStdBuffer});
  Ego3DPoseNet loaded(test_util::tiny_config());
  // Statistics set before loading must not survive it: the old network had none.
  loaded->autoencoder->set_pose_statistics(torch::ones({16, 3}), torch::full({16, 3}, 2.0));
  deserialize_module(*loaded, bytes, "old.ckpt");
  EXPECT_FALSE(loaded->autoencoder->has_pose_statistics());
  loaded->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor left = torch::randn({2, 3, 64, 64}), right = torch::randn({2, 3, 64, 64});
  EXPECT_TRUE(torch::equal(loaded->forward(left, right).stage2.pose,
                           old->forward(left, right).stage2.pose));
  // The allowance is for those two buffers only.
  for (const char* other : {".running_mean", ".pose_decoder.out.bias"}) {
    try {
      deserialize_module(*loaded, archive_without(*old, {other}), "old.ckpt");
      ADD_FAILURE() << "loaded without " << other;
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find("missing tensor"), std::string::npos) << e.what();
    }
  }
}

TEST_F(CheckpointTest, TorchvisionResNet18WeightsLoadByName) {
  torch::manual_seed(11);
  ResNet18Encoder source(ResNet18Options{});
  {
    // Non-default BN statistics, so buffers are checked as well.
    torch::NoGradGuard no_grad;
    source->bn1->running_mean.uniform_(-1.0, 1.0);
  }
  save_torchvision_format(source, path("resnet18.pt"));
  torch::manual_seed(12);
  ResNet18Encoder target(ResNet18Options{});
  const int loaded = load_torchvision_resnet18(target, path("resnet18.pt"));
  EXPECT_EQ(loaded,
            static_cast<int>(source->named_parameters().size() + source->named_buffers().size()));
  for (const auto& p : source->named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value(), target->named_parameters()[p.key()])) << p.key();
  }
  EXPECT_TRUE(torch::equal(source->bn1->running_mean, target->bn1->running_mean));

  // Without fc the encoder ignores the file's fc; a narrow encoder is refused.
  ResNet18Encoder no_fc(ResNet18Options{64, false});
  EXPECT_EQ(load_torchvision_resnet18(no_fc, path("resnet18.pt")), loaded - 2);
  ResNet18Encoder narrow(ResNet18Options{16, false});
  EXPECT_THROW(load_torchvision_resnet18(narrow, path("resnet18.pt")), CheckpointError);
}

TEST_F(CheckpointTest, TorchvisionFileMissingATensorIsRejected) {
  std::map<std::string, torch::Tensor> dict;
  ResNet18Encoder source(ResNet18Options{});
  for (const auto& p : source->named_parameters()) {
    if (p.key() != "layer3.1.conv2.weight") dict[p.key()] = p.value();
  }
  save_tensor_dict(dict, path("partial.pt"));
  try {
    (void)load_torchvision_resnet18(source, path("partial.pt"));
    ADD_FAILURE() << "loaded an incomplete file";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("layer3.1.conv2.weight"), std::string::npos) << e.what();
  }
  write_all(path("garbage.pt"), "garbage");
  EXPECT_THROW(load_torchvision_resnet18(source, path("garbage.pt")), CheckpointError);
}

}  // namespace
}  // namespace ego3dpose::model
