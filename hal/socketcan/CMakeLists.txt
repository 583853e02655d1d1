# The CAN-bus welder over SocketCAN (CAN_RAW): Linux headers only.
file(GLOB SEAMTRACK_SOCKETCAN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(seamtrack_hal_socketcan STATIC ${SEAMTRACK_SOCKETCAN_SOURCES})
target_link_libraries(seamtrack_hal_socketcan PUBLIC seamtrack_hal seamtrack_config
                      PRIVATE Threads::Threads seamtrack_warnings)
seamtrack_backend_status(socketcan "built (welder over CAN_RAW)")
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
