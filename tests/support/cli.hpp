#pragma once
// Runs an `ego3dpose` subcommand in-process, parsed as the program would parse its arguments;
// exceptions from the command propagate.

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace ego3dpose::test {

// `add` registers the subcommand (an app::add_*_command); `args` start with its name.
inline void run_subcommand(void (*add)(CLI::App&), std::vector<std::string> args) {
  args.insert(args.begin(), "ego3dpose");
  CLI::App app;
  add(app);
  std::vector<char*> argv;
  for (auto& a : args)
    argv.push_back(a.data());
  app.parse(static_cast<int>(argv.size()), argv.data());
}

}  // namespace ego3dpose::test
