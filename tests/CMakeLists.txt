find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests of the pure libraries and the config loader: one executable, every file in unit/.
function(seamtrack_unit_executable target)
  add_executable(${target} ${ARGN})
  target_link_libraries(${target} PRIVATE seamtrack_simrun seamtrack_runtime seamtrack_job $<TARGET_NAME_IF_EXISTS:seamtrack_hal_sim> seamtrack_hal seamtrack_config seamtrack_extract seamtrack_core
                        ${OpenCV_LIBS} GTest::gtest GTest::gtest_main GTest::gmock seamtrack_warnings)
  target_compile_definitions(${target} PRIVATE
    SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SEAMTRACK_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
endfunction()
file(GLOB SEAMTRACK_UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
seamtrack_unit_executable(seamtrack_unit_tests ${SEAMTRACK_UNIT_TEST_SOURCES})
target_link_libraries(seamtrack_unit_tests PRIVATE $<TARGET_NAME_IF_EXISTS:seamtrack_calib>)
gtest_discover_tests(seamtrack_unit_tests TEST_PREFIX "unit." DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS "unit")

# For the TSan pass of tools/test only: the unit tests of the concurrent parts (queues, slots,
# clocks, threads, logging, the simulated cell, the pipeline in lockstep, the supervisor, the
# control socket, the pipeline flying a move and searching), so that a TSan build compiles these 15 test
# files rather than all of unit/,
# and not the calibration library.
if(SEAMTRACK_SANITIZE STREQUAL "thread")
  file(GLOB SEAMTRACK_CONCURRENCY_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_rt_*.cpp)
  foreach(f IN ITEMS logging sim_cell sim_robot pipeline pipeline_move pipeline_search safety control_socket)
    list(APPEND SEAMTRACK_CONCURRENCY_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_${f}.cpp)
  endforeach()
  seamtrack_unit_executable(seamtrack_concurrency_tests ${SEAMTRACK_CONCURRENCY_TEST_SOURCES})
endif()

# Tests of the HAL backends: one executable per backend (tests/hal/<name>/*.cpp), built when
# the backend is (hal/<name>/ defines seamtrack_hal_<name>); `common` holds the tests of the
# backend-independent parts (the robot_io welder, the factory). Label "hal".
foreach(b IN ITEMS common aravis v4l2 tcp modbus socketcan)
  file(GLOB hal_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hal/${b}/*.cpp)
  if(hal_test_sources AND (b STREQUAL "common" OR TARGET seamtrack_hal_${b}))
    add_executable(seamtrack_hal_${b}_tests ${hal_test_sources})
    target_link_libraries(seamtrack_hal_${b}_tests PRIVATE seamtrack_runtime seamtrack_hal seamtrack_config
                          seamtrack_core $<TARGET_NAME_IF_EXISTS:seamtrack_hal_${b}>
                          GTest::gtest GTest::gtest_main GTest::gmock seamtrack_warnings)
    target_compile_definitions(seamtrack_hal_${b}_tests PRIVATE
      SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      SEAMTRACK_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
    target_include_directories(seamtrack_hal_${b}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support
                               ${CMAKE_CURRENT_SOURCE_DIR}/hal/${b})
    gtest_discover_tests(seamtrack_hal_${b}_tests TEST_PREFIX "hal.${b}." DISCOVERY_TIMEOUT 60
                         PROPERTIES LABELS "hal")
  endif()
endforeach()

# Program-level tests: run the built binaries as a user would (see programs/*.sh).
file(GLOB SEAMTRACK_PROGRAM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/programs/*.sh)
foreach(script IN LISTS SEAMTRACK_PROGRAM_TESTS)
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME program.${name}
           COMMAND bash ${script} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR})
  set_tests_properties(program.${name} PROPERTIES LABELS "program" TIMEOUT 120)
endforeach()
if(TEST program.locate)
  # One localisation: ~7 s single-threaded Release (measured 9 s for the whole script).
  set_tests_properties(program.locate PROPERTIES TIMEOUT 180)
endif()
if(TEST program.daemon_job)
  # A localisation, then one weld's move and track on the wall clock (~60 s).
  set_tests_properties(program.daemon_job PROPERTIES TIMEOUT 300)
endif()
if(TEST program.sim_job)
  # A localisation and three welds tracked in lockstep (docs/jobs.md).
  set_tests_properties(program.sim_job PROPERTIES TIMEOUT 600)
endif()

if(SEAMTRACK_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB SEAMTRACK_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  if(SEAMTRACK_BENCH_SOURCES)
    add_executable(seamtrack_bench ${SEAMTRACK_BENCH_SOURCES})
    target_link_libraries(seamtrack_bench PRIVATE seamtrack_simrun seamtrack_runtime seamtrack_config $<TARGET_NAME_IF_EXISTS:seamtrack_hal_sim> seamtrack_hal seamtrack_core ${OpenCV_LIBS}
                          benchmark::benchmark benchmark::benchmark_main)
    set_target_properties(seamtrack_bench PROPERTIES OUTPUT_NAME seamtrack-bench)
    # OpenCV contrib's KCF tracker, benchmarked as the ROI-tracking alternative (MULTI §3.1.1).
    find_package(OpenCV 4 QUIET COMPONENTS tracking)
    if(TARGET opencv_tracking)
      target_link_libraries(seamtrack_bench PRIVATE opencv_tracking)
      target_compile_definitions(seamtrack_bench PRIVATE SEAMTRACK_HAVE_KCF=1)
    endif()
  endif()
endif()

# Allocation tests: their own executable, because they replace the global operator new to
# count heap allocations on the real-time paths (which must make none in steady state).
# Not in the sanitizers' builds: their runtimes replace operator new, and every test there
# would skip.
file(GLOB SEAMTRACK_ALLOC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/alloc/*.cpp)
if(SEAMTRACK_ALLOC_TEST_SOURCES AND NOT SEAMTRACK_SANITIZE)
  add_executable(seamtrack_alloc_tests ${SEAMTRACK_ALLOC_TEST_SOURCES})
  target_link_libraries(seamtrack_alloc_tests PRIVATE seamtrack_simrun seamtrack_runtime $<TARGET_NAME_IF_EXISTS:seamtrack_hal_sim>
                        seamtrack_hal seamtrack_config seamtrack_extract seamtrack_core ${OpenCV_LIBS} GTest::gtest GTest::gtest_main seamtrack_warnings)
  target_compile_definitions(seamtrack_alloc_tests PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(seamtrack_alloc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  gtest_discover_tests(seamtrack_alloc_tests TEST_PREFIX "alloc." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "alloc")
endif()

# Offline seam reconstruction (issue 10): stages, scan format errors and the accuracy on
# simulated scans of a spatial lap joint and V-groove. Label "recon".
file(GLOB SEAMTRACK_RECON_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/recon/*.cpp)
if(SEAMTRACK_RECON_TEST_SOURCES)
  add_executable(seamtrack_recon_tests ${SEAMTRACK_RECON_TEST_SOURCES})
  target_link_libraries(seamtrack_recon_tests PRIVATE seamtrack_recon_sim seamtrack_recon seamtrack_hal_sim seamtrack_config
                        seamtrack_core ${OpenCV_LIBS} GTest::gtest GTest::gtest_main seamtrack_warnings)
  target_compile_definitions(seamtrack_recon_tests PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(seamtrack_recon_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  gtest_discover_tests(seamtrack_recon_tests TEST_PREFIX "recon." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "recon")
endif()

# Localisation tests (job files, Open3D localisation, assembly variations): their own
# executable, built when seamtrack_locate is (Open3D found).
file(GLOB SEAMTRACK_LOCATE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/locate/*.cpp)
if(SEAMTRACK_LOCATE_TEST_SOURCES AND TARGET seamtrack_locate)
  add_executable(seamtrack_locate_tests ${SEAMTRACK_LOCATE_TEST_SOURCES})
  target_link_libraries(seamtrack_locate_tests PRIVATE seamtrack_locate seamtrack_job seamtrack_config seamtrack_core
                        GTest::gtest GTest::gtest_main seamtrack_warnings)
  target_compile_definitions(seamtrack_locate_tests PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # COST: ctest -j2 starts these first (a clean build has no timing data), so that the
  # 20-placement accuracy test (3.5 min) does not run alone at the end.
  gtest_discover_tests(seamtrack_locate_tests TEST_PREFIX "locate." DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS "locate" TIMEOUT 900 COST 1000)
endif()
