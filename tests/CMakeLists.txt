# One test executable per source folder; tests/<folder>/*_test.cpp mirror <folder>/.
include(GoogleTest)
set(QL_SOURCE_DIR ${PROJECT_SOURCE_DIR})

function(quadland_test_folder folder libs)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(name test_${folder})
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE ${libs} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE QL_SOURCE_DIR="${QL_SOURCE_DIR}"
                             QL_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 600)
endfunction()

quadland_test_folder(common quadland_common)
quadland_test_folder(estimator quadland_estimator)
quadland_test_folder(controller quadland_controller)
quadland_test_folder(onboard "quadland_onboard;nlohmann_json::nlohmann_json")
if(TARGET test_onboard)
  add_dependencies(test_onboard quadland-onboard)  # the node-mavlink test runs it
endif()
if(QUADLAND_BUILD_SIM)
  quadland_test_folder(sim "quadland_sim;nlohmann_json::nlohmann_json")
  # Command-line tests run build/quadland as a user would.
  file(GLOB app_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/*_test.cpp)
  if(app_srcs)
    add_executable(test_app ${app_srcs})
    target_link_libraries(test_app PRIVATE GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json
                          quadland_common quadland_sim)
    target_compile_definitions(test_app PRIVATE QL_SOURCE_DIR="${QL_SOURCE_DIR}"
                               QL_QUADLAND="$<TARGET_FILE:quadland>")
    add_dependencies(test_app quadland quadland-onboard)  # onboard_replay_test runs both
    gtest_discover_tests(test_app WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60
                         PROPERTIES TIMEOUT 600)
  endif()
  # Plot scripts (Debian's python3-matplotlib) on a tiny land + sweep run.
  add_test(NAME plot_scripts COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regression/plot-scripts-test
           $<TARGET_FILE:quadland> ${CMAKE_BINARY_DIR}/plot_scripts_test)
  set_tests_properties(plot_scripts PROPERTIES TIMEOUT 600 ENVIRONMENT LP_NUM_THREADS=1)
  # The sweep report in a real browser (Debian's headless Chromium through playwright-core):
  # label browser; the page is what it checks, so the sanitizer stage leaves it out.
  add_test(NAME report_browser
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/report-browser-test $<TARGET_FILE:quadland>
                   ${CMAKE_BINARY_DIR}/report_browser_test)
  set_tests_properties(report_browser PROPERTIES LABELS browser TIMEOUT 600 PROCESSORS 2)
  # CI regression: fixed-seed sweep against tests/regression/baseline.json (scripts/rebaseline).
  add_test(NAME regression_landing
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/regression/regression.py check
                   --quadland $<TARGET_FILE:quadland> --out ${CMAKE_BINARY_DIR}/regression --jobs 2)
  set_tests_properties(regression_landing PROPERTIES LABELS regression TIMEOUT 900 PROCESSORS 2
                       ENVIRONMENT LP_NUM_THREADS=1)
  # Sweeps through scripts/slurm-sweep on a private single-node Slurm cluster, started and
  # stopped by a fixture (tests/slurm/cluster; label slurm, skip with ctest -LE slurm).
  set(ql_slurm_dir ${CMAKE_BINARY_DIR}/slurm_cluster)
  set(ql_slurm_test /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_sweep_test.py)
  add_test(NAME slurm_cluster_start
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm/cluster start ${ql_slurm_dir})
  add_test(NAME slurm_cluster_stop
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm/cluster stop ${ql_slurm_dir})
  set_tests_properties(slurm_cluster_start PROPERTIES FIXTURES_SETUP slurm_cluster LABELS slurm
                       TIMEOUT 120)
  set_tests_properties(slurm_cluster_stop PROPERTIES FIXTURES_CLEANUP slurm_cluster LABELS slurm
                       TIMEOUT 120)
  foreach(mode match cancel)
    add_test(NAME slurm_sweep_${mode}
             COMMAND ${ql_slurm_test} ${mode} --quadland $<TARGET_FILE:quadland>
                     --cluster ${ql_slurm_dir} --work ${CMAKE_BINARY_DIR}/slurm_sweep_${mode})
    set_tests_properties(slurm_sweep_${mode} PROPERTIES FIXTURES_REQUIRED slurm_cluster
                         RESOURCE_LOCK slurm_cluster LABELS slurm TIMEOUT 600 PROCESSORS 2
                         ENVIRONMENT LP_NUM_THREADS=1)
  endforeach()
  add_test(NAME slurm_sweep_bad_input
           COMMAND ${ql_slurm_test} bad-input --quadland $<TARGET_FILE:quadland>
                   --work ${CMAKE_BINARY_DIR}/slurm_sweep_bad_input)
  set_tests_properties(slurm_sweep_bad_input PROPERTIES LABELS slurm TIMEOUT 300
                       ENVIRONMENT LP_NUM_THREADS=1)
endif()
