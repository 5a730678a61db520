// Fuzz target: the checkpoint container (model::parse_checkpoint): magic, version, metadata
// length, JSON metadata with the model config, and the checksummed sections. The libtorch
// archives inside the sections are libtorch's to parse and are not reached here.
//
// Input: the file's bytes. Expected outcome for bad input: CheckpointError. A file that parses
// must survive our writer: what encode_checkpoint writes parses back to the same config,
// progress fields and section bytes.

#include <cstdint>
#include <cstdlib>
#include <string>

#include <ego3dpose/model/checkpoint_format.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using ego3dpose::model::CheckpointError;
  using ego3dpose::model::CheckpointFile;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  CheckpointFile file;
  try {
    file = ego3dpose::model::parse_checkpoint(bytes, "fuzz.ckpt");
  } catch (const CheckpointError&) {
    return 0;
  }
  const std::string written = ego3dpose::model::encode_checkpoint(file.info, file.sections);
  CheckpointFile again;
  try {
    again = ego3dpose::model::parse_checkpoint(written, "written.ckpt");
  } catch (const CheckpointError&) {
    std::abort();  // we cannot read what we wrote
  }
  const auto& a = file.info;
  const auto& b = again.info;
  if (a.model.to_json() != b.model.to_json() || a.stage != b.stage || a.epoch != b.epoch ||
      a.step != b.step || a.source_revision != b.source_revision ||
      a.created_utc != b.created_utc || a.training_config != b.training_config ||
      file.sections != again.sections) {
    std::abort();
  }
  return 0;
}
