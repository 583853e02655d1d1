# One library per HAL backend, built when its dependency is found. Each backend folder
# adds itself to SEAMTRACK_BACKEND_SUMMARY (shown at the end of configure).
#
# A backend is listed here with the state of its dependency even before its code exists,
# so the configure summary says plainly which backends this build has.
function(seamtrack_backend_status name state)
  set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} "${name}: ${state}" PARENT_SCOPE)
endfunction()

# The interfaces' small implementation part (status names, the wall clock).
file(GLOB SEAMTRACK_HAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(seamtrack_hal STATIC ${SEAMTRACK_HAL_SOURCES})
target_link_libraries(seamtrack_hal PUBLIC seamtrack_core seamtrack_config PRIVATE seamtrack_warnings)

pkg_check_modules(ARAVIS QUIET IMPORTED_TARGET aravis-0.8)
pkg_check_modules(MODBUS QUIET IMPORTED_TARGET libmodbus)

set(backends sim aravis v4l2 tcp modbus socketcan)
foreach(b IN LISTS backends)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${b}/CMakeLists.txt)
    add_subdirectory(${b})
  else()
    if(b STREQUAL "aravis")
      if(ARAVIS_FOUND)
        set(dep "aravis-0.8 found")
      else()
        set(dep "aravis-0.8 not found")
      endif()
    elseif(b STREQUAL "modbus")
      if(MODBUS_FOUND)
        set(dep "libmodbus found")
      else()
        set(dep "libmodbus not found")
      endif()
    else()
      set(dep "no external dependency")
    endif()
    seamtrack_backend_status(${b} "not implemented yet (${dep})")
  endif()
endforeach()
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
