# Fuzz targets: each fuzz_<name>.cpp passes one input to a parser; the only exceptions allowed
# out are the parser's documented error types, so anything else (a crash, a sanitizer report,
# another exception, a hang) is a finding. Seed corpora: fuzz/corpus/<name>/.
#  - QUADLAND_BUILD_FUZZ (clang): fuzz_<name>, libFuzzer executables (scripts/run-fuzz).
#  - QUADLAND_BUILD_TESTS: fuzz_<name>_replay runs the entry point on the seeds and on the
#    regression inputs tests/fuzz_regression/<name>/ (each crash found, kept) as a ctest test.
set(QL_FUZZ_NAMES board camera mavlink replay_events estimate_image)
if(QUADLAND_BUILD_SIM)
  list(APPEND QL_FUZZ_NAMES scene randomize)
endif()
set(QL_FUZZ_LIBS_board quadland_estimator)
set(QL_FUZZ_LIBS_camera quadland_estimator)
set(QL_FUZZ_LIBS_estimate_image quadland_estimator)
set(QL_FUZZ_LIBS_mavlink quadland_onboard)
set(QL_FUZZ_LIBS_replay_events quadland_onboard)
set(QL_FUZZ_LIBS_scene quadland_sim)
set(QL_FUZZ_LIBS_randomize quadland_sim)

foreach(n ${QL_FUZZ_NAMES})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${n}.cpp)
  if(QUADLAND_BUILD_FUZZ)
    add_executable(fuzz_${n} ${src})
    target_link_options(fuzz_${n} PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(fuzz_${n} PRIVATE QL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_link_libraries(fuzz_${n} PRIVATE ${QL_FUZZ_LIBS_${n}})
  endif()
  if(QUADLAND_BUILD_TESTS)
    add_executable(fuzz_${n}_replay ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_compile_definitions(fuzz_${n}_replay PRIVATE QL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_link_libraries(fuzz_${n}_replay PRIVATE ${QL_FUZZ_LIBS_${n}})
    file(GLOB inputs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${n}/*
         ${PROJECT_SOURCE_DIR}/tests/fuzz_regression/${n}/*)
    add_test(NAME fuzz_regression_${n} COMMAND fuzz_${n}_replay ${inputs})
    set_tests_properties(fuzz_regression_${n} PROPERTIES TIMEOUT 300 ENVIRONMENT LP_NUM_THREADS=1)
  endif()
endforeach()
