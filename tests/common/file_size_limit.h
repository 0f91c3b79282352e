// Test helper: runs code under a file size limit (ulimit -f), in a child process.
#pragma once

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <functional>

namespace quadland::testing {

// Runs body in a forked child limited to `bytes` per file, SIGXFSZ ignored so that a write past
// the limit fails with EFBIG; returns body's value as the child's exit status (100 + signal
// when it died).
inline int InChildWithFileLimit(rlim_t bytes, const std::function<int()>& body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit lim{bytes, bytes};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    ::_exit(body());
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 100 + WTERMSIG(status);
}

}  // namespace quadland::testing
