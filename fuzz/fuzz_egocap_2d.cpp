// Fuzz target: EgoCap's 2D annotation file dataset.txt (data::read_egocap_2d).
//
// Input: the file's contents. Expected outcome for bad input: DatasetError. A file that parses
// must give 18 finite joints per frame and no subject/camera/frame twice.

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <set>
#include <string>
#include <string_view>

#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace d = ego3dpose::data;
  const std::string path = ego3dpose::fuzz::write_scratch(
      "dataset.txt", std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    std::set<std::array<int, 3>> seen;
    for (const d::EgoCap2DAnnotation& a : d::read_egocap_2d(path)) {
      if (a.joints_px.size() != static_cast<size_t>(d::kEgoCapJoints)) std::abort();
      for (const auto& p : a.joints_px) {
        if (!std::isfinite(p.x()) || !std::isfinite(p.y())) std::abort();
      }
      for (int dim : a.dimensions) {
        if (dim < 1) std::abort();
      }
      if (a.image.empty() || !seen.insert({a.subject, a.camera, a.frame}).second) std::abort();
    }
  } catch (const d::DatasetError&) {
  }
  return 0;
}
