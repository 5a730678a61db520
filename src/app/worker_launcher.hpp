#pragma once
// `ego3dpose train --nproc N`: starts N local worker processes of a data-parallel run, the way
// torchrun's standalone mode does on one machine, and waits for them.
//
// Each worker runs `program args...` with the torchrun variables set (RANK 0..N-1, WORLD_SIZE N,
// LOCAL_RANK, LOCAL_WORLD_SIZE, MASTER_ADDR 127.0.0.1 and a free loopback MASTER_PORT, or the
// launcher's own MASTER_PORT when set). When one worker fails (a non-zero exit or a signal), the
// launcher names it and stops the others with SIGTERM at once, rather than leaving them to
// time out on their next collective; SIGINT and SIGTERM sent to the launcher reach every worker.
//
// Thread contract: call from the main thread; blocks until every worker has exited.

#include <string>
#include <vector>

namespace ego3dpose::app {

struct WorkerExit {
  int rank = 0;
  int code = 0;  // the exit status, or 128 + the signal
};

struct LaunchResult {
  int code = 0;  // 0 when every worker succeeded, else the first failed worker's code
  std::vector<WorkerExit> workers;
};

// Throws std::runtime_error when a worker cannot be started (the ones started are stopped).
LaunchResult launch_workers(const std::string& program, const std::vector<std::string>& args,
                            int nproc);

// The path of the running executable (/proc/self/exe), for a program that launches itself.
std::string this_executable();

}  // namespace ego3dpose::app
