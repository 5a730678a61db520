// A driver for the fuzz targets without libFuzzer: replays every seed once, then mutates the
// seeds at random for a set time. CI builds the targets with it in the GCC ASan + UBSan tree
// (-DEGO3DPOSE_FUZZ_REPLAY=ON), from the objects that tree compiles anyway, instead of building
// every module a further time with clang. Its mutations are blind (no coverage feedback), so it
// is a smoke test and a regression guard; scripts/fuzz.sh (clang, libFuzzer) is the fuzzer.
//
//   fuzz_<target> [--seconds S] [--max-len N] [--seed N] [--artifact PREFIX] PATH...
//
// PATH: seed files or folders of them. Exit status 0 when every input ran clean, 2 on bad
// arguments. A failing input (a sanitizer report, an uncaught exception, a crash) is written
// to PREFIX<execution number> before the process ends, and its path printed.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <sanitizer/common_interface_defs.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv) __attribute__((weak));

namespace {

using Bytes = std::vector<uint8_t>;

// The input being run, so the death and terminate handlers can save it. One thread only.
const Bytes* g_current = nullptr;
std::string g_artifact_prefix;
uint64_t g_execution = 0;

void save_current_input() {
  if (g_current == nullptr) return;
  const std::string path = g_artifact_prefix + std::to_string(g_execution);
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(g_current->data()),
            static_cast<std::streamsize>(g_current->size()));
  std::fprintf(stderr, "fuzz replay: failing input (%zu bytes) written to %s\n", g_current->size(),
               path.c_str());
  g_current = nullptr;
}

[[noreturn]] void on_terminate() {
  std::fprintf(stderr, "fuzz replay: uncaught exception\n");
  if (const auto e = std::current_exception()) {
    try {
      std::rethrow_exception(e);
    } catch (const std::exception& error) {
      std::fprintf(stderr, "  what(): %s\n", error.what());
    } catch (...) {
    }
  }
  save_current_input();
  std::abort();
}

void run_one(const Bytes& input) {
  g_current = &input;
  ++g_execution;
  // A copy the size of the input, so reading one byte past it is a heap overflow ASan reports.
  const auto copy = std::make_unique<uint8_t[]>(std::max<size_t>(input.size(), 1));
  std::copy(input.begin(), input.end(), copy.get());
  LLVMFuzzerTestOneInput(copy.get(), input.size());
  g_current = nullptr;
}

// libFuzzer-style mutations, chosen blindly: bit flips, interesting bytes, insertions, erasures,
// duplicated and spliced ranges, truncation.
class Mutator {
 public:
  Mutator(uint64_t seed, size_t max_len) : random_(seed), max_len_(max_len) {}

  Bytes mutate(const Bytes& base, const std::vector<Bytes>& seeds) {
    Bytes out = base;
    const int count = 1 + static_cast<int>(below(4));
    for (int i = 0; i < count; ++i)
      mutate_once(out, seeds);
    if (out.size() > max_len_) out.resize(max_len_);
    return out;
  }

  size_t below(size_t n) {
    return n == 0 ? 0 : std::uniform_int_distribution<size_t>(0, n - 1)(random_);
  }

 private:
  void mutate_once(Bytes& data, const std::vector<Bytes>& seeds) {
    static constexpr uint8_t kInteresting[] = {0,   1,   0x7f, 0x80, 0xff, '\n', '"', ':',
                                               '{', '}', '[',  ']',  '-',  '.',  'e', '9'};
    switch (below(7)) {
      case 0:  // flip a bit
        if (!data.empty()) data[below(data.size())] ^= static_cast<uint8_t>(1u << below(8));
        break;
      case 1:  // an interesting byte in place of one
        if (!data.empty()) data[below(data.size())] = kInteresting[below(sizeof kInteresting)];
        break;
      case 2:  // insert a byte
        data.insert(data.begin() + static_cast<std::ptrdiff_t>(below(data.size() + 1)),
                    static_cast<uint8_t>(below(256)));
        break;
      case 3: {  // erase a range
        if (data.empty()) break;
        const size_t at = below(data.size());
        const size_t n = 1 + below(std::min<size_t>(data.size() - at, 16));
        data.erase(data.begin() + static_cast<std::ptrdiff_t>(at),
                   data.begin() + static_cast<std::ptrdiff_t>(at + n));
        break;
      }
      case 4: {  // duplicate a range
        if (data.empty()) break;
        const size_t at = below(data.size());
        const size_t n = 1 + below(std::min<size_t>(data.size() - at, 64));
        const Bytes range(data.begin() + static_cast<std::ptrdiff_t>(at),
                          data.begin() + static_cast<std::ptrdiff_t>(at + n));
        data.insert(data.begin() + static_cast<std::ptrdiff_t>(below(data.size() + 1)),
                    range.begin(), range.end());
        break;
      }
      case 5: {  // splice: a range of another seed
        const Bytes& other = seeds[below(seeds.size())];
        if (other.empty()) break;
        const size_t at = below(other.size());
        const size_t n = 1 + below(other.size() - at);
        data.insert(data.begin() + static_cast<std::ptrdiff_t>(below(data.size() + 1)),
                    other.begin() + static_cast<std::ptrdiff_t>(at),
                    other.begin() + static_cast<std::ptrdiff_t>(at + n));
        break;
      }
      default:  // truncate
        if (!data.empty()) data.resize(below(data.size()));
        break;
    }
  }

  std::mt19937_64 random_;
  size_t max_len_;
};

Bytes read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

int usage(const char* why) {
  std::fprintf(stderr,
               "fuzz replay: %s\nusage: fuzz_<target> [--seconds S] [--max-len N] [--seed N] "
               "[--artifact PREFIX] PATH...\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 0;
  size_t max_len = 1 << 16;
  uint64_t seed = 1;
  g_artifact_prefix = "./fuzz-replay-failure-";
  std::vector<std::filesystem::path> paths;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    try {
      if (arg == "--seconds" && has_value) {
        seconds = std::stod(argv[++i]);
      } else if (arg == "--max-len" && has_value) {
        max_len = std::stoul(argv[++i]);
      } else if (arg == "--seed" && has_value) {
        seed = std::stoull(argv[++i]);
      } else if (arg == "--artifact" && has_value) {
        g_artifact_prefix = argv[++i];
      } else if (arg.rfind("--", 0) == 0) {
        return usage(("unknown option " + arg).c_str());
      } else {
        paths.emplace_back(arg);
      }
    } catch (const std::exception&) {
      return usage(("bad value for " + arg).c_str());
    }
  }

  std::vector<Bytes> seeds;
  for (const auto& path : paths) {
    std::error_code error;
    if (std::filesystem::is_directory(path, error)) {
      std::vector<std::filesystem::path> files;
      for (const auto& entry : std::filesystem::directory_iterator(path))
        if (entry.is_regular_file()) files.push_back(entry.path());
      std::sort(files.begin(), files.end());  // the same order on every machine
      for (const auto& file : files)
        seeds.push_back(read_file(file));
    } else if (std::filesystem::is_regular_file(path, error)) {
      seeds.push_back(read_file(path));
    } else {
      return usage(("no such file or folder: " + path.string()).c_str());
    }
  }
  if (seeds.empty()) return usage("no seeds");

  std::set_terminate(on_terminate);
  __sanitizer_set_death_callback(save_current_input);
  if (LLVMFuzzerInitialize != nullptr) LLVMFuzzerInitialize(&argc, &argv);

  for (const auto& input : seeds)
    run_one(input);
  const uint64_t replayed = g_execution;

  Mutator mutator(seed, max_len);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    run_one(mutator.mutate(seeds[mutator.below(seeds.size())], seeds));
  }
  std::printf("fuzz replay: %llu seeds, %llu mutated inputs in %.0f s, clean\n",
              static_cast<unsigned long long>(replayed),
              static_cast<unsigned long long>(g_execution - replayed), seconds);
  return 0;
}
