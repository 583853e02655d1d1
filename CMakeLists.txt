cmake_minimum_required(VERSION 3.25)
project(seamtrack VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Real-time laser seam tracking for robotic arc welding")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(SEAMTRACK_WERROR "Treat warnings as errors" ON)
option(SEAMTRACK_BUILD_TESTS "Build the tests" ON)
option(SEAMTRACK_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(SEAMTRACK_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only; see tools/fuzz)" OFF)
set(SEAMTRACK_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")

# Warnings for our own targets only (third-party headers come in as SYSTEM through
# their imported targets).
add_library(seamtrack_warnings INTERFACE)
target_compile_options(seamtrack_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
  -Wunused -Woverloaded-virtual -Wconversion -Wsign-conversion -Wnull-dereference
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${SEAMTRACK_WERROR}>:-Werror>)
if(SEAMTRACK_SANITIZE)
  add_compile_options(-fsanitize=${SEAMTRACK_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${SEAMTRACK_SANITIZE})
endif()

# ---- dependencies (all from Debian packages; see tools/install-deps) ----
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d ximgproc)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)

configure_file(include/seamtrack/version.hpp.in ${CMAKE_BINARY_DIR}/generated/seamtrack/version.hpp @ONLY)

# ---- core: pure algorithms, no threads, clocks or I/O ----
file(GLOB_RECURSE SEAMTRACK_CORE_SOURCES CONFIGURE_DEPENDS src/core/*.cpp)
add_library(seamtrack_core STATIC ${SEAMTRACK_CORE_SOURCES})
target_include_directories(seamtrack_core PUBLIC include ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(seamtrack_core PUBLIC Eigen3::Eigen PRIVATE seamtrack_warnings)

# ---- config: typed cell configuration loaded from YAML, with validation ----
file(GLOB_RECURSE SEAMTRACK_CONFIG_SOURCES CONFIGURE_DEPENDS src/config/*.cpp)
add_library(seamtrack_config STATIC ${SEAMTRACK_CONFIG_SOURCES})
target_link_libraries(seamtrack_config PUBLIC seamtrack_core PRIVATE yaml-cpp seamtrack_warnings)

# ---- extract: laser stripe centre line and joint features (pure, OpenCV only for cv::Mat
# helpers and the baseline; no threads, clocks or I/O) ----
file(GLOB_RECURSE SEAMTRACK_EXTRACT_SOURCES CONFIGURE_DEPENDS src/extract/*.cpp)
add_library(seamtrack_extract STATIC ${SEAMTRACK_EXTRACT_SOURCES})
target_include_directories(seamtrack_extract SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(seamtrack_extract PUBLIC seamtrack_core opencv_core opencv_imgproc PRIVATE seamtrack_warnings)

# ---- calib: sensor calibration (camera, laser plane, hand-eye, square check); pure code on
# cv::Mat and the core model types, no threads, clocks or file I/O (the CLI reads the files) ----
file(GLOB_RECURSE SEAMTRACK_CALIB_SOURCES CONFIGURE_DEPENDS src/calib/*.cpp)
add_library(seamtrack_calib STATIC ${SEAMTRACK_CALIB_SOURCES})
target_include_directories(seamtrack_calib SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(seamtrack_calib PUBLIC seamtrack_core seamtrack_extract opencv_core opencv_imgproc opencv_calib3d
                      PRIVATE yaml-cpp seamtrack_warnings)

# ---- recon: offline seam reconstruction from a segmented laser scan (issue 10); pure code on
# the scan files' text, cv::Mat and Eigen, no threads, clocks or file I/O (the CLI reads the
# files). OpenCV contrib's ximgproc gives the Zhang-Suen thinning. seamtrack_recon_sim: simulated
# scans of the simulator's workpieces (the tests and `seamtrack scan-sim`). ----
file(GLOB SEAMTRACK_RECON_SOURCES CONFIGURE_DEPENDS src/recon/*.cpp)
add_library(seamtrack_recon STATIC ${SEAMTRACK_RECON_SOURCES})
target_include_directories(seamtrack_recon SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(seamtrack_recon PUBLIC seamtrack_core seamtrack_config opencv_core opencv_imgproc opencv_ximgproc
                      PRIVATE yaml-cpp seamtrack_warnings)
file(GLOB SEAMTRACK_RECON_SIM_SOURCES CONFIGURE_DEPENDS src/recon/sim/*.cpp)
add_library(seamtrack_recon_sim STATIC ${SEAMTRACK_RECON_SIM_SOURCES})
target_link_libraries(seamtrack_recon_sim PUBLIC seamtrack_recon seamtrack_hal_sim PRIVATE seamtrack_warnings)

# ---- job: multi-seam job files (MULTI §3.2 Table 1, ASSY): typed, validated YAML; pure types ----
file(GLOB_RECURSE SEAMTRACK_JOB_SOURCES CONFIGURE_DEPENDS src/job/*.cpp)
add_library(seamtrack_job STATIC ${SEAMTRACK_JOB_SOURCES})
target_link_libraries(seamtrack_job PUBLIC seamtrack_config seamtrack_core PRIVATE seamtrack_warnings)

# ---- locate: workpiece localisation and assembly variations (MULTI §3.2.2, ASSY §3) with
# Open3D; its headers stay in src/locate (the public headers use Eigen types only) ----
find_package(Open3D QUIET)
if(Open3D_FOUND)
  file(GLOB_RECURSE SEAMTRACK_LOCATE_SOURCES CONFIGURE_DEPENDS src/locate/*.cpp)
  add_library(seamtrack_locate STATIC ${SEAMTRACK_LOCATE_SOURCES})
  target_link_libraries(seamtrack_locate PUBLIC seamtrack_job seamtrack_core PRIVATE Open3D::Open3D seamtrack_warnings)
  set(SEAMTRACK_LOCATE_SUMMARY "Open3D ${Open3D_VERSION}")
else()
  set(SEAMTRACK_LOCATE_SUMMARY "off (Open3D not found: apt install libopen3d-dev)")
endif()

# ---- runtime: the real-time pipeline, the supervisor, the daemon and the job runner on the HAL's
# interfaces; the factory (backends.cpp) picks the backends by name. Threads and I/O live here ----
file(GLOB_RECURSE SEAMTRACK_RUNTIME_SOURCES CONFIGURE_DEPENDS src/runtime/*.cpp)
add_library(seamtrack_runtime STATIC ${SEAMTRACK_RUNTIME_SOURCES})
target_link_libraries(seamtrack_runtime PUBLIC seamtrack_config seamtrack_extract seamtrack_hal_sim seamtrack_hal spdlog::spdlog fmt::fmt Threads::Threads
                      PRIVATE nlohmann_json::nlohmann_json seamtrack_warnings)
if(SYSTEMD_FOUND)
  target_link_libraries(seamtrack_runtime PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(seamtrack_runtime PRIVATE SEAMTRACK_HAVE_SYSTEMD=1)
endif()

# ---- HAL backends: one library each, built when its dependency is found ----
set(SEAMTRACK_BACKEND_SUMMARY "")
add_subdirectory(hal)
# The real backends the runtime's factory can create (hal/<name>/ defines seamtrack_hal_<name>
# when the backend is built): linked, and SEAMTRACK_HAVE_<NAME>=1 for backends.cpp.
foreach(b IN ITEMS aravis v4l2 tcp modbus socketcan)
  string(TOUPPER ${b} B)
  if(TARGET seamtrack_hal_${b})
    target_link_libraries(seamtrack_runtime PUBLIC seamtrack_hal_${b})
    target_compile_definitions(seamtrack_runtime PRIVATE SEAMTRACK_HAVE_${B}=1)
  else()
    target_compile_definitions(seamtrack_runtime PRIVATE SEAMTRACK_HAVE_${B}=0)
  endif()
endforeach()

# ---- simrun: the drivers that run the simulated cell against the pipeline in lockstep and
# measure it against the simulator's truth (`seamtrack sim`, the closed-loop tests) ----
file(GLOB_RECURSE SEAMTRACK_SIMRUN_SOURCES CONFIGURE_DEPENDS src/simrun/*.cpp)
add_library(seamtrack_simrun STATIC ${SEAMTRACK_SIMRUN_SOURCES})
target_link_libraries(seamtrack_simrun PUBLIC seamtrack_runtime seamtrack_hal_sim PRIVATE seamtrack_warnings)

# ---- programs ----
add_executable(seamtrackd src/programs/seamtrackd.cpp)
target_link_libraries(seamtrackd PRIVATE seamtrack_runtime seamtrack_job CLI11::CLI11 nlohmann_json::nlohmann_json seamtrack_warnings)
file(GLOB SEAMTRACK_CLI_SOURCES CONFIGURE_DEPENDS src/programs/cli/*.cpp)
add_executable(seamtrack src/programs/seamtrack.cpp ${SEAMTRACK_CLI_SOURCES})
target_link_libraries(seamtrack PRIVATE seamtrack_simrun seamtrack_runtime seamtrack_hal_sim seamtrack_calib seamtrack_recon seamtrack_recon_sim seamtrack_job ${OpenCV_LIBS} CLI11::CLI11
                      nlohmann_json::nlohmann_json seamtrack_warnings)
# Both programs localise workpieces when Open3D is there (seamtrackd --job, seamtrack locate).
foreach(prog seamtrackd seamtrack)
  if(TARGET seamtrack_locate)
    target_link_libraries(${prog} PRIVATE seamtrack_locate)
    target_compile_definitions(${prog} PRIVATE SEAMTRACK_HAVE_LOCATE=1)
  else()
    target_compile_definitions(${prog} PRIVATE SEAMTRACK_HAVE_LOCATE=0)
  endif()
endforeach()

# ---- install (cmake --install; the .deb below packs the same tree) ----
# Only the two programs are installed: the libraries are static, the tests and benchmarks
# stay in the build tree. Layout: docs/install.md.
include(GNUInstallDirs)
set(SEAMTRACK_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING
    "Where the systemd unit goes (relative: below the install prefix; Debian: lib/systemd/system)")
set(SEAMTRACK_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING
    "Where the sysusers.d file goes (relative: below the install prefix)")
set(SEAMTRACK_CONFIG_DIR "/etc/seamtrack" CACHE PATH
    "Where the unit reads the cells' configs (CELL.yaml); created empty by the install")

install(TARGETS seamtrack RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS seamtrackd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
file(GLOB SEAMTRACK_DOCS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${SEAMTRACK_DOCS} DESTINATION ${CMAKE_INSTALL_DOCDIR})
# Example configs and scenarios, to copy from: a cell's own config goes to /etc/seamtrack.
file(GLOB SEAMTRACK_EXAMPLE_CONFIGS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/*.yaml)
install(FILES ${SEAMTRACK_EXAMPLE_CONFIGS} DESTINATION ${CMAKE_INSTALL_DATADIR}/seamtrack/examples)
install(DIRECTORY config/scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/seamtrack/examples
        FILES_MATCHING PATTERN "*.yaml")
install(FILES systemd/seamtrack.sysusers DESTINATION ${SEAMTRACK_SYSUSERS_DIR} RENAME seamtrack.conf)
install(DIRECTORY DESTINATION ${SEAMTRACK_CONFIG_DIR})

# The unit's ExecStart must name seamtrackd where it is installed. CMAKE_INSTALL_FULL_SBINDIR
# is computed from the prefix at configure time, but `cmake --install --prefix P` and cpack
# (prefix /usr) install under another prefix, so the unit is configured again at install
# time, from the prefix in effect then. The configure-time copy in the build tree
# (build/systemd/seamtrackd@.service) is only for reading.
set(SEAMTRACK_UNIT_IN ${PROJECT_SOURCE_DIR}/systemd/seamtrackd@.service.in)
set(SEAMTRACKD_PATH ${CMAKE_INSTALL_FULL_SBINDIR}/seamtrackd)
set(SEAMTRACK_DOC_DIR ${CMAKE_INSTALL_FULL_DOCDIR})
configure_file(${SEAMTRACK_UNIT_IN} ${CMAKE_BINARY_DIR}/systemd/seamtrackd@.service @ONLY)
configure_file(cmake/install-unit.cmake.in ${CMAKE_BINARY_DIR}/cmake/install-unit.cmake @ONLY)
install(SCRIPT ${CMAKE_BINARY_DIR}/cmake/install-unit.cmake)

# ---- Debian package: `cmake --build build --target package` or `cd build && cpack -G DEB` ----
set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "seamtrack")
set(CPACK_PACKAGE_VENDOR "seamtrack developers")
set(CPACK_PACKAGE_CONTACT "seamtrack developers <seamtrack@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)     # seamtrack_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "seamtrack developers <seamtrack@localhost>")
# The extended description (the synopsis is CPACK_PACKAGE_DESCRIPTION_SUMMARY; cpack indents).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "seamtrackd follows the weld joint with a laser line sensor and streams corrections to
the robot, with a supervisor that turns the arc off and stops the robot on any fault.
One systemd instance per cell (seamtrackd@CELL, config /etc/seamtrack/CELL.yaml);
seamtrack is the command-line tool (config check, calibration, simulation).")
set(CPACK_DEBIAN_PACKAGE_SECTION "misc")
set(CPACK_DEBIAN_PACKAGE_PRIORITY "optional")
# Library dependencies from dpkg-shlibdeps (package dpkg-dev); the postinst creates the user
# with systemd-sysusers or, failing that, adduser.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd | adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/packaging/debian/postinst
    ${PROJECT_SOURCE_DIR}/packaging/debian/prerm
    ${PROJECT_SOURCE_DIR}/packaging/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)

if(SEAMTRACK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SEAMTRACK_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

message(STATUS "")
message(STATUS "seamtrack ${PROJECT_VERSION} configuration summary")
message(STATUS "  build type        : ${CMAKE_BUILD_TYPE}")
message(STATUS "  sanitizers        : ${SEAMTRACK_SANITIZE}")
message(STATUS "  OpenCV            : ${OpenCV_VERSION}")
message(STATUS "  journald logging  : ${SYSTEMD_FOUND}")
message(STATUS "  localisation      : ${SEAMTRACK_LOCATE_SUMMARY}")
message(STATUS "  HAL backends      :")
foreach(line IN LISTS SEAMTRACK_BACKEND_SUMMARY)
  message(STATUS "    ${line}")
endforeach()
message(STATUS "  tests             : ${SEAMTRACK_BUILD_TESTS}")
message(STATUS "")
