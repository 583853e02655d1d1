# The tcp robot backend: velocity streaming over TCP, dialects ur (Universal Robots) and
# generic (seamtrack's line protocol; docs/protocols.md). POSIX sockets only, no external
# dependency. The wire encoders/decoders (tcp_protocol.cpp) are pure functions, also built
# into the fuzz targets (tests/fuzz, -DSEAMTRACK_FUZZ=ON).
add_library(seamtrack_hal_tcp STATIC ${CMAKE_CURRENT_SOURCE_DIR}/tcp_protocol.cpp
                                     ${CMAKE_CURRENT_SOURCE_DIR}/tcp_robot.cpp)
target_link_libraries(seamtrack_hal_tcp PUBLIC seamtrack_hal seamtrack_config
                      PRIVATE seamtrack_warnings Threads::Threads)
seamtrack_backend_status(tcp "built (dialects ur, generic)")
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
