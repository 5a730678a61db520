#pragma once
// The checkpoint container: header, JSON metadata and checksummed sections (docs/model.md
// "Checkpoints"). Torch-free, so the parser also builds in the sanitizer and fuzz builds, where
// libtorch (not built with ASan) is left out; the tensors inside the sections are
// nn/checkpoint.hpp's.
//
// File layout (little-endian), version 1:
//   16 bytes  magic "EGO3DPOSE-CKPT\n\0"
//   u32       format version
//   u64       metadata length N, then N bytes of JSON metadata; metadata["sections"] lists
//             {name, bytes, fnv1a64} of each section in file order
//   sections  concatenated bytes: "model" and "optimizer" are libtorch archives
//             (torch::serialize::OutputArchive zip); the trainer's "trainer" section is JSON
// A file with another magic, a newer version, a truncated body, a bad checksum or malformed
// metadata is rejected with a CheckpointError that names the file and says which.
//
// Thread contract: free functions; safe from any thread on distinct files.

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>

#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose::model {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr uint32_t kCheckpointVersion = 1;

struct CheckpointInfo {
  ModelConfig model;
  std::string stage;            // "stage1", "stage2", "untrained", …
  int64_t epoch = 0;            // completed epochs of `stage`
  int64_t step = 0;             // optimiser steps of `stage`
  std::string source_revision;  // git revision of the code that wrote the file
  std::string created_utc;      // ISO 8601
  std::string training_config;  // the trainer's full config as JSON (may be empty)
};

struct CheckpointFile {
  CheckpointInfo info;
  std::map<std::string, std::string> sections;
};

// The source revision this library was built from ("unknown" outside a git checkout).
std::string build_source_revision();

// The file's bytes; an empty source_revision / created_utc is filled with this build's / now.
std::string encode_checkpoint(const CheckpointInfo& info,
                              const std::map<std::string, std::string>& sections);
// Parses a whole file's bytes; `what` (the path) starts every error message.
CheckpointFile parse_checkpoint(const std::string& bytes, const std::string& what);

// Writes atomically (temp file + fsync + rename). Section "model" must be present for load_model.
void write_checkpoint(const std::string& path, const CheckpointInfo& info,
                      const std::map<std::string, std::string>& sections);
// Throws CheckpointError (cannot open, bad magic, unsupported version, truncated, checksum, bad
// metadata).
CheckpointFile read_checkpoint(const std::string& path);

}  // namespace ego3dpose::model
