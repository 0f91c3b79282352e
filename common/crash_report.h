// A fatal signal (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT) prints the program's name, the
// signal and a raw backtrace to stderr, then ends the process with that same signal, so callers
// still see it (exit status 128 + N, a core where enabled). The frames are printed as
// `module(+offset)`: `addr2line -f -C -e MODULE OFFSET` names them.
#pragma once

namespace quadland {

// Installs the handlers for the process; program is kept by pointer (give a string literal).
void InstallCrashReport(const char* program);

}  // namespace quadland
