# libFuzzer targets (QUADLAND_BUILD_FUZZ=ON, clang). Each fuzz_<name> reads one input and
# passes it to a parser; the only exceptions allowed out are the parser's documented error
# types, so anything else (a crash, a sanitizer report, another exception, a hang) is a finding.
# Seed corpora: fuzz/corpus/<name>/. scripts/run-fuzz runs them.
set(QL_FUZZ_TARGETS fuzz_board fuzz_camera fuzz_mavlink fuzz_replay_log)
if(QUADLAND_BUILD_SIM)
  list(APPEND QL_FUZZ_TARGETS fuzz_scene fuzz_randomize)
endif()
list(APPEND QL_FUZZ_TARGETS fuzz_estimate_image)

foreach(t ${QL_FUZZ_TARGETS})
  add_executable(${t} ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${t} PRIVATE QL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
target_link_libraries(fuzz_board PRIVATE quadland_estimator)
target_link_libraries(fuzz_camera PRIVATE quadland_estimator)
target_link_libraries(fuzz_estimate_image PRIVATE quadland_estimator)
target_link_libraries(fuzz_mavlink PRIVATE quadland_onboard)
target_link_libraries(fuzz_replay_log PRIVATE quadland_onboard)
if(QUADLAND_BUILD_SIM)
  target_link_libraries(fuzz_scene PRIVATE quadland_sim)
  target_link_libraries(fuzz_randomize PRIVATE quadland_sim)
endif()
