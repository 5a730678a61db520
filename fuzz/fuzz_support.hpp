#pragma once
// Helpers shared by the fuzz targets: a private scratch folder for parsers that read paths,
// splitting one input into several files, and silencing the loggers.
//
// Thread contract: libFuzzer calls a target from one thread; these helpers assume that.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/core/calibration_io.hpp>
#include <ego3dpose/core/config_reader.hpp>

namespace ego3dpose {
class CameraModel;
}

namespace ego3dpose::fuzz {

// Separates the files of a multi-file input (EuRoC folders, DeepMimic motion + character).
inline constexpr std::string_view kPartSeparator = "\n--8<--\n";

// A folder private to this process, created on first use and removed at normal exit.
const std::string& scratch_dir();

// Writes `contents` to scratch_dir()/relative (creating parent folders), replacing what was
// there; returns the full path.
std::string write_scratch(const std::string& relative, std::string_view contents);

// Splits the input at kPartSeparator into exactly `parts` pieces: the last keeps any further
// separators, missing pieces are empty.
std::vector<std::string_view> split_parts(const uint8_t* data, size_t size, size_t parts);

// Turns every module logger off, so a run prints only libFuzzer's own lines.
void quiet_logging();

// Uses a camera a parser returned the way the pipeline does (project, unproject, describe),
// so a model that validation let through with unusable parameters shows up as UB or a crash.
void exercise_camera(const CameraModel& camera);

// The body of a calibration-reader target: the input becomes the file `name`, `load(path)`
// reads it, and a camera that loads is exercised. CalibrationError and ConfigError are the
// expected outcomes for bad input; anything else escapes to libFuzzer as a bug.
template <typename Loader>
void fuzz_camera_file(const uint8_t* data, size_t size, const std::string& name, Loader load) {
  const std::string path =
      write_scratch(name, std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    const auto camera = load(path);
    exercise_camera(*camera);
  } catch (const CalibrationError&) {
  } catch (const ConfigError&) {
  }
}

// Joins files with kPartSeparator (the seed generator's inverse of split_parts).
std::string join_parts(const std::vector<std::string>& parts);

}  // namespace ego3dpose::fuzz
