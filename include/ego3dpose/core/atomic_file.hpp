#pragma once
// Reading whole files, and writing them so that a crash never leaves one half-written: write a
// temporary file beside the target, fsync it, rename it over the target, fsync the folder.

#include <functional>
#include <ostream>
#include <string>

namespace ego3dpose {

// The whole file as bytes; throws std::runtime_error "<path>: cannot open: <errno message>".
std::string read_file(const std::string& path);

// Throws std::runtime_error naming the path and errno's message on failure; the target is then
// untouched and the temporary file removed.
void write_file_atomically(const std::string& path, const std::string& contents);
// The same with a writer callback (for large binary files); the stream is binary.
void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& writer);

}  // namespace ego3dpose
