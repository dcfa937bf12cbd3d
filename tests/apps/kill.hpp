// Starts a shell command and kills it with SIGKILL after a delay, for the crash-safety tests of
// the tools (issue 19: a tool killed at a random moment leaves nothing a resumed run would read).
#pragma once

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

extern char** environ;

namespace gmap::test {

/// Runs `/bin/sh -c "exec <command>"` (so the tool itself is the child), sends it SIGKILL after
/// `delay` unless it ended first, and reaps it.
/// @return true if the kill interrupted it, false if it had already exited
inline bool run_and_kill(const std::string& command, std::chrono::milliseconds delay) {
  const std::string line = "exec " + command;
  const char* argv[] = {"/bin/sh", "-c", line.c_str(), nullptr};
  pid_t pid = 0;
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0)
    return false;
  const auto until = std::chrono::steady_clock::now() + delay;
  int status = 0;
  while (std::chrono::steady_clock::now() < until) {
    if (waitpid(pid, &status, WNOHANG) == pid) return false;  // ended before the kill
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

/// Wall time of f() in milliseconds.
template <class F>
long long time_ms(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() -
                                                               t0)
      .count();
}

}  // namespace gmap::test
