// Fuzz target: a dataset's per-frame ground-truth JSON (data::parse_frame_json), ours or a real
// UnrealEgo file.
//
// Input: the JSON text. Expected outcome for bad input: DatasetError. A frame that parses must
// give its joints or a DatasetError naming the missing one, and must survive our writer: what
// frame_to_json writes parses back and writes the same text.

#include <cstdint>
#include <cstdlib>
#include <string>

#include <ego3dpose/data/unrealego_format.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using ego3dpose::data::DatasetError;
  using ego3dpose::data::FrameRecord;
  const std::string text(reinterpret_cast<const char*>(data), size);
  FrameRecord frame;
  try {
    frame = ego3dpose::data::parse_frame_json(text, "fuzz.json");
  } catch (const DatasetError&) {
    return 0;
  }
  for (int view = 0; view < 2; ++view) {
    try {
      (void)frame.pts3d(view, "fuzz.json");
      (void)frame.pts2d(view, "fuzz.json");
      (void)frame.pelvis(view, "fuzz.json");
    } catch (const DatasetError&) {
    }
  }
  const std::string written = ego3dpose::data::frame_to_json(frame);
  FrameRecord again;
  try {
    again = ego3dpose::data::parse_frame_json(written, "written.json");
  } catch (const DatasetError&) {
    std::abort();  // we cannot read what we wrote
  }
  if (ego3dpose::data::frame_to_json(again) != written) std::abort();
  return 0;
}
