cmake_minimum_required(VERSION 3.22)
project(quadland VERSION 0.1.0 LANGUAGES C CXX)

# QUADLAND_BUILD_SIM=OFF builds the flight libraries (common, estimator, controller) alone:
# no Bullet and no OSMesa are searched for or linked. That is the onboard configuration.
option(QUADLAND_BUILD_SIM "Build the simulator (links Bullet and OSMesa)" ON)
option(QUADLAND_BUILD_TESTS "Build the tests" ON)
option(QUADLAND_BUILD_BENCH "Build the benchmarks" ON)
# Sanitizers for every target, e.g. "address,undefined" (errors are fatal: no recovery).
set(QUADLAND_SANITIZE "" CACHE STRING "Sanitizers (-fsanitize=...), empty for none")
# libFuzzer targets in fuzz/ (clang only); instruments every library for coverage.
option(QUADLAND_BUILD_FUZZ "Build the libFuzzer targets (clang)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(QUADLAND_SANITIZE)
  add_compile_options(-fsanitize=${QUADLAND_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${QUADLAND_SANITIZE} -fno-sanitize-recover=all)
endif()
if(QUADLAND_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "QUADLAND_BUILD_FUZZ needs clang (libFuzzer), e.g. CXX=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco videoio)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(common)
add_subdirectory(estimator)
add_subdirectory(controller)
add_subdirectory(flight)
add_subdirectory(onboard)
if(QUADLAND_BUILD_SIM)
  find_package(Bullet REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
  # `quadland board --out FILE.pdf` draws the vector board with cairo (Debian libcairo2-dev).
  pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo-pdf)
  add_subdirectory(sim)
endif()
add_subdirectory(app)

if(QUADLAND_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(QUADLAND_BUILD_FUZZ OR QUADLAND_BUILD_TESTS)
  add_subdirectory(fuzz)  # libFuzzer targets and/or their regression replays
endif()
if(QUADLAND_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
