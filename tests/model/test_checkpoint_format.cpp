// The torch-free checkpoint container (checkpoint_format.hpp): what encode_checkpoint writes
// parses back field for field, and malformed metadata — wrong types, numbers that do not fit,
// section sizes that overflow, duplicate sections — is a CheckpointError naming the file, never
// undefined behaviour. Builds in the sanitizer build too (no libtorch).
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/model/checkpoint_format.hpp>

namespace ego3dpose::model {
namespace {

constexpr size_t kFixedHeader = 16 + 4 + 8;

CheckpointInfo sample_info() {
  CheckpointInfo info;
  info.model = ModelConfig::from_preset("lite");
  info.model.heatmap.decoder_batchnorm = true;
  info.stage = "stage2";
  info.epoch = 3;
  info.step = 4110;
  info.source_revision = "abc123";
  info.created_utc = "2026-12-12T12:00:00Z";
  info.training_config = R"({"batch_size": 16})";
  return info;
}

// A container whose metadata is `meta` verbatim, followed by `body`.
std::string with_metadata(const std::string& meta, const std::string& body = "") {
  std::string out = encode_checkpoint(sample_info(), {}).substr(0, 20);
  const uint64_t n = meta.size();
  char len[8];
  std::memcpy(len, &n, sizeof len);
  out.append(len, sizeof len);
  return out + meta + body;
}

std::string error_of(const std::string& bytes) {
  try {
    (void)parse_checkpoint(bytes, "/models/x.ckpt");
  } catch (const CheckpointError& e) {
    return e.what();
  }
  return "";
}

// The metadata of a valid one-section file, for a test to break.
nlohmann::json valid_metadata() {
  const std::string bytes = encode_checkpoint(sample_info(), {{"model", "weights"}});
  uint64_t n = 0;
  std::memcpy(&n, bytes.data() + 20, sizeof n);
  return nlohmann::json::parse(bytes.substr(kFixedHeader, n));
}

std::string file_with(const nlohmann::json& meta) {
  return with_metadata(meta.dump(), "weights");
}

TEST(CheckpointFormat, EncodedFileParsesBackFieldForField) {
  const CheckpointInfo info = sample_info();
  const std::string bytes =
      encode_checkpoint(info, {{"model", std::string("\0\1weights", 9)}, {"trainer", "{}"}});
  const CheckpointFile file = parse_checkpoint(bytes, "x.ckpt");
  EXPECT_EQ(file.info.model.to_json(), info.model.to_json());
  EXPECT_TRUE(file.info.model.heatmap.decoder_batchnorm);
  EXPECT_EQ(file.info.stage, "stage2");
  EXPECT_EQ(file.info.epoch, 3);
  EXPECT_EQ(file.info.step, 4110);
  EXPECT_EQ(file.info.source_revision, "abc123");
  EXPECT_EQ(file.info.created_utc, info.created_utc);
  EXPECT_EQ(file.info.training_config, info.training_config);
  ASSERT_EQ(file.sections.size(), 2u);
  EXPECT_EQ(file.sections.at("model"), std::string("\0\1weights", 9));
  EXPECT_EQ(file.sections.at("trainer"), "{}");
}

TEST(CheckpointFormat, AnEmptyRevisionAndTimeAreFilledIn) {
  CheckpointInfo info = sample_info();
  info.source_revision.clear();
  info.created_utc.clear();
  const CheckpointFile file = parse_checkpoint(encode_checkpoint(info, {}), "x.ckpt");
  EXPECT_EQ(file.info.source_revision, build_source_revision());
  EXPECT_EQ(file.info.created_utc.size(), 20u) << file.info.created_utc;
}

TEST(CheckpointFormat, NumbersOfTheWrongKindAreErrorsNotUndefinedBehaviour) {
  using nlohmann::json;
  // nlohmann's get<int64_t>() of 3.3e19 is a float-cast overflow (UB); these must be errors.
  const std::vector<std::pair<std::string, json>> top = {
      {"epoch", 3.3e19}, {"step", json(UINT64_MAX)}, {"epoch", "three"}, {"stage", 2}};
  for (const auto& [key, value] : top) {
    json meta = valid_metadata();
    meta[key] = value;
    const std::string message = error_of(file_with(meta));
    EXPECT_NE(message.find("/models/x.ckpt"), std::string::npos) << key << "=" << value;
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << key << ": " << message;
  }
  const std::vector<std::pair<std::string, json>> section = {
      {"bytes", -7}, {"bytes", 1e30}, {"fnv1a64", 1.5}, {"name", json::array()}};
  for (const auto& [key, value] : section) {
    json meta = valid_metadata();
    meta["sections"][0][key] = value;
    const std::string message = error_of(file_with(meta));
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << key << ": " << message;
  }
}

TEST(CheckpointFormat, SectionSizesThatOverflowAreTruncationNotAWrap) {
  // offset + (2^64 - 1) wraps around to below the file size in unsigned arithmetic.
  nlohmann::json meta = valid_metadata();
  meta["sections"][0]["bytes"] = UINT64_MAX;
  const std::string message = error_of(file_with(meta));
  EXPECT_NE(message.find("truncated"), std::string::npos) << message;
  EXPECT_NE(message.find("'model'"), std::string::npos) << message;
}

TEST(CheckpointFormat, MalformedMetadataIsNamed) {
  const std::string not_object = error_of(with_metadata("[1, 2]"));
  EXPECT_NE(not_object.find("not an object"), std::string::npos) << not_object;
  const std::string bad_json = error_of(with_metadata("{\"stage\": "));
  EXPECT_NE(bad_json.find("corrupt checkpoint metadata"), std::string::npos) << bad_json;
  const std::string missing = error_of(with_metadata("{}"));
  EXPECT_NE(missing.find("lacks the field 'model'"), std::string::npos) << missing;
  nlohmann::json meta = valid_metadata();
  meta["sections"] = nlohmann::json::object();
  const std::string sections = error_of(file_with(meta));
  EXPECT_NE(sections.find("'sections' is not a list"), std::string::npos) << sections;
  meta = valid_metadata();
  meta["model"]["preset"] = "huge";
  const std::string bad_model = error_of(file_with(meta));
  EXPECT_NE(bad_model.find("bad model config"), std::string::npos) << bad_model;
  EXPECT_NE(bad_model.find("huge"), std::string::npos) << bad_model;
  // Found by the 10-minute fuzz run: a width beyond int was cast (undefined behaviour).
  meta = valid_metadata();
  meta["model"]["heatmap"]["lateral"] = {16, 240000069141388.0, 48, 96};
  const std::string wide = error_of(file_with(meta));
  EXPECT_NE(wide.find("lateral"), std::string::npos) << wide;
}

TEST(CheckpointFormat, DuplicateSectionsAreRejected) {
  nlohmann::json meta = valid_metadata();
  meta["sections"].push_back(meta["sections"][0]);
  const std::string message = error_of(with_metadata(meta.dump(), "weightsweights"));
  EXPECT_NE(message.find("two sections named 'model'"), std::string::npos) << message;
}

}  // namespace
}  // namespace ego3dpose::model
