#pragma once
// Glob patterns on names (`*` any run, `?` one character; no classes), matched against the whole
// name: held-out take names (SynthConfig::unseen_takes) and photo file names (photo_library).

#include <string>
#include <vector>

namespace ego3dpose::sim {

bool matches_any_pattern(const std::string& name, const std::vector<std::string>& patterns);

}  // namespace ego3dpose::sim
