# The simulated welding cell: a first-class HAL backend (camera, robot, welder) with a
# workpiece whose ground truth is known. No external dependency beyond the core ones.
file(GLOB SEAMTRACK_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(seamtrack_hal_sim STATIC ${SEAMTRACK_SIM_SOURCES})
target_link_libraries(seamtrack_hal_sim PUBLIC seamtrack_hal seamtrack_config seamtrack_core
                      PRIVATE yaml-cpp ${OpenCV_LIBS} seamtrack_warnings)
target_include_directories(seamtrack_hal_sim PRIVATE ${OpenCV_INCLUDE_DIRS})
seamtrack_backend_status(sim "built")
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
