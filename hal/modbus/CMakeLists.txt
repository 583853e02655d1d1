# The modbus robot and welder (Modbus/TCP with libmodbus): built when pkg-config finds
# libmodbus (hal/CMakeLists.txt looks for it).
if(MODBUS_FOUND)
  file(GLOB SEAMTRACK_MODBUS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  add_library(seamtrack_hal_modbus STATIC ${SEAMTRACK_MODBUS_SOURCES})
  target_link_libraries(seamtrack_hal_modbus PUBLIC seamtrack_hal seamtrack_config
                        PRIVATE PkgConfig::MODBUS seamtrack_warnings Threads::Threads)
  # modbus_codec.hpp / modbus_link.hpp: for the backend's tests.
  target_include_directories(seamtrack_hal_modbus PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  seamtrack_backend_status(modbus "built (libmodbus ${MODBUS_VERSION})")
else()
  seamtrack_backend_status(modbus "not built (libmodbus not found)")
endif()
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
