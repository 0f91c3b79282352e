# The quadland command line (SPEC §7). Needs the simulator.
if(QUADLAND_BUILD_SIM)
  file(GLOB QL_APP_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  add_executable(quadland ${QL_APP_SRC})
  target_link_libraries(quadland PRIVATE quadland_sim CLI11::CLI11 nlohmann_json::nlohmann_json)
  # cmd_board: zlib's crc32 for the PNG pHYs chunk; the default board asset's location.
  find_package(ZLIB REQUIRED)
  target_link_libraries(quadland PRIVATE ZLIB::ZLIB PkgConfig::CAIRO)
  target_compile_definitions(quadland PRIVATE QL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # -rdynamic: the crash report's backtrace (common/crash_report.h) names the functions.
  set_target_properties(quadland PROPERTIES ENABLE_EXPORTS ON)
endif()
