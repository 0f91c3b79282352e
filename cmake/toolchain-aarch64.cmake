# CMake toolchain file: cross-compile for 64-bit ARM Linux (Raspberry Pi 4/5, Jetson, ...) with
# Debian's crossbuild-essential-arm64 (aarch64-linux-gnu-gcc/g++), against a sysroot of Debian
# arm64 packages. scripts/cross-build-arm64 makes the sysroot and passes its path in
# QL_ARM64_SYSROOT (cache variable, or the environment variable of the same name).
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

if(NOT QL_ARM64_SYSROOT)
  set(QL_ARM64_SYSROOT "$ENV{QL_ARM64_SYSROOT}")
endif()
if(NOT QL_ARM64_SYSROOT OR NOT EXISTS "${QL_ARM64_SYSROOT}/usr/include")
  message(FATAL_ERROR "toolchain-aarch64: QL_ARM64_SYSROOT ('${QL_ARM64_SYSROOT}') is not an "
                      "arm64 sysroot; scripts/cross-build-arm64 makes one")
endif()
# try_compile projects see the same sysroot.
set(ENV{QL_ARM64_SYSROOT} "${QL_ARM64_SYSROOT}")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES QL_ARM64_SYSROOT)

set(CMAKE_SYSROOT "${QL_ARM64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH "${QL_ARM64_SYSROOT}")
# Programs (code generators) run on the build machine; libraries, headers and CMake package
# files come from the sysroot only, never from the build machine's amd64 /usr.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
# Shared libraries pulled in by OpenCV's own dependencies (BLAS/LAPACK live in subfolders that
# Debian's alternatives system would link; the sysroot has no alternatives).
set(_ql_rpl "")
foreach(d lib/aarch64-linux-gnu usr/lib/aarch64-linux-gnu usr/lib/aarch64-linux-gnu/blas
          usr/lib/aarch64-linux-gnu/lapack usr/lib/aarch64-linux-gnu/openblas-pthread)
  string(APPEND _ql_rpl " -Wl,-rpath-link,${QL_ARM64_SYSROOT}/${d}")
endforeach()
set(CMAKE_EXE_LINKER_FLAGS_INIT "${_ql_rpl}")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "${_ql_rpl}")
