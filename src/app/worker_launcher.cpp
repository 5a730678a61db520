#include "worker_launcher.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string_view>

#include <fmt/format.h>
#include <pthread.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <ego3dpose/core/distributed_env.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/publish/ports.hpp>

namespace ego3dpose::app {

namespace {

// The launcher's workers, for the signal handler that passes SIGINT/SIGTERM on.
volatile sig_atomic_t g_worker_count = 0;
pid_t g_workers[1024];

void forward_signal(int signal) {
  for (sig_atomic_t i = 0; i < g_worker_count; ++i)
    ::kill(g_workers[i], signal);
}

int exit_code(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 1;
}

pid_t start_worker(const std::string& program, const std::vector<std::string>& args,
                   const DistributedEnv& env) {
  std::vector<std::string> owned{program};
  owned.insert(owned.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : owned)
    argv.push_back(a.data());
  argv.push_back(nullptr);
  // Until it execs, a child would run the launcher's forwarding handler for SIGINT/SIGTERM and
  // so survive a stop sent then (a worker sleeping on after a peer failed). So the signals are
  // blocked across fork; the child puts the default actions back before unblocking them, and a
  // stop that came in between then ends it.
  sigset_t stops, old_mask;
  ::sigemptyset(&stops);
  ::sigaddset(&stops, SIGINT);
  ::sigaddset(&stops, SIGTERM);
  ::pthread_sigmask(SIG_BLOCK, &stops, &old_mask);
  const pid_t pid = ::fork();
  if (pid == 0) {
    struct sigaction default_action {};
    default_action.sa_handler = SIG_DFL;
    ::sigaction(SIGINT, &default_action, nullptr);
    ::sigaction(SIGTERM, &default_action, nullptr);
    ::pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
    for (const auto& [name, value] : env.variables())
      ::setenv(name.c_str(), value.c_str(), 1);
    ::execv(program.c_str(), argv.data());
    ::_exit(127);  // exec failed: the launcher reports the code
  }
  const int fork_errno = errno;
  ::pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  if (pid < 0) {
    throw std::runtime_error(fmt::format("train --nproc: cannot start worker {}: fork: {}",
                                         env.rank, std::strerror(fork_errno)));
  }
  return pid;
}

}  // namespace

std::string this_executable() {
  return std::filesystem::read_symlink("/proc/self/exe").string();
}

LaunchResult launch_workers(const std::string& program, const std::vector<std::string>& args,
                            int nproc) {
  if (nproc < 1 || nproc > static_cast<int>(std::size(g_workers))) {
    throw std::invalid_argument(
        fmt::format("--nproc {}: must be between 1 and {}", nproc, std::size(g_workers)));
  }
  const auto log = log::get("app");
  // The workers' world, read as a worker would read it (so a malformed MASTER_PORT of the
  // launcher's own environment is refused naming it); ranks are set per worker below.
  const char* own_port = std::getenv("MASTER_PORT");
  const std::string port =
      own_port != nullptr ? own_port : std::to_string(publish::free_loopback_port());
  const std::string world = std::to_string(nproc);
  DistributedEnv env = DistributedEnv::from([&](const char* name) -> std::optional<std::string> {
    const std::string_view n(name);
    if (n == "RANK") return "0";
    if (n == "WORLD_SIZE" || n == "LOCAL_WORLD_SIZE") return world;
    if (n == "MASTER_ADDR") return "127.0.0.1";
    if (n == "MASTER_PORT") return port;
    return std::nullopt;
  });
  log->info("starting {} workers (rendezvous 127.0.0.1:{})", nproc, env.master_port);

  struct sigaction forward {};
  forward.sa_handler = forward_signal;
  struct sigaction old_int {
  }, old_term{};
  ::sigaction(SIGINT, &forward, &old_int);
  ::sigaction(SIGTERM, &forward, &old_term);
  std::vector<pid_t> pids;
  auto stop_others = [&](int signal) {
    for (pid_t pid : pids)
      ::kill(pid, signal);
  };
  try {
    for (int rank = 0; rank < nproc; ++rank) {
      env.rank = rank;
      env.local_rank = rank;
      pids.push_back(start_worker(program, args, env));
      g_workers[rank] = pids.back();
      g_worker_count = rank + 1;
    }
  } catch (...) {
    stop_others(SIGTERM);
    for (pid_t pid : pids)
      ::waitpid(pid, nullptr, 0);
    g_worker_count = 0;
    ::sigaction(SIGINT, &old_int, nullptr);
    ::sigaction(SIGTERM, &old_term, nullptr);
    throw;
  }

  LaunchResult result;
  size_t running = pids.size();
  while (running > 0) {
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    const auto it = std::find(pids.begin(), pids.end(), pid);
    if (it == pids.end()) continue;  // not one of ours
    --running;
    const WorkerExit exit{static_cast<int>(it - pids.begin()), exit_code(status)};
    result.workers.push_back(exit);
    *it = -pid;  // exited: not signalled again
    if (exit.code != 0 && result.code == 0) {
      result.code = exit.code;
      log->error("worker {} of {} failed ({}); stopping the others", exit.rank, nproc,
                 WIFSIGNALED(status) ? fmt::format("killed by signal {}", WTERMSIG(status))
                                     : fmt::format("exit status {}", exit.code));
      for (pid_t other : pids) {
        if (other > 0) ::kill(other, SIGTERM);
      }
    }
  }
  g_worker_count = 0;
  ::sigaction(SIGINT, &old_int, nullptr);
  ::sigaction(SIGTERM, &old_term, nullptr);
  return result;
}

}  // namespace ego3dpose::app
