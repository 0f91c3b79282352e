#include "common/crash_report.h"

#include <execinfo.h>
#include <unistd.h>

#include <csignal>
#include <cstring>

// Under AddressSanitizer its own report is the better one: the handlers are left to it.
#if defined(__SANITIZE_ADDRESS__)
#define QL_HAS_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define QL_HAS_ASAN 1
#endif
#endif
#ifndef QL_HAS_ASAN
#define QL_HAS_ASAN 0
#endif

namespace quadland {
namespace {

const char* g_program = "quadland";

void Write(const char* s) {
  const ssize_t ignored = ::write(STDERR_FILENO, s, std::strlen(s));
  (void)ignored;
}

// Async-signal-safe calls only, but for backtrace(), whose first call may allocate: that call
// is made at install time.
void OnFatalSignal(int sig) {
  Write(g_program);
  Write(": fatal signal ");
  const char* name = sigabbrev_np(sig);
  Write(name ? name : "?");
  Write(", backtrace:\n");
  void* frames[64];
  const int n = ::backtrace(frames, 64);
  ::backtrace_symbols_fd(frames, n, STDERR_FILENO);
  std::signal(sig, SIG_DFL);
  ::raise(sig);
}

}  // namespace

void InstallCrashReport(const char* program) {
  if (QL_HAS_ASAN) return;
  g_program = program;
  void* warm[1];
  ::backtrace(warm, 1);
  struct sigaction sa {};
  sa.sa_handler = &OnFatalSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | SA_NODEFER;
  const int fatal[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
  for (const int sig : fatal) ::sigaction(sig, &sa, nullptr);
}

}  // namespace quadland
