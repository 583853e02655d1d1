# The Aravis camera backend (GigE Vision and USB3 Vision through Aravis 0.8), built when
# pkg-config finds aravis-0.8 (hal/CMakeLists.txt looks for it). Aravis's and glib's headers
# come in as SYSTEM through the imported target, so our warnings stay on for our code only.
if(ARAVIS_FOUND)
  add_library(seamtrack_hal_aravis STATIC ${CMAKE_CURRENT_SOURCE_DIR}/aravis_camera.cpp)
  target_include_directories(seamtrack_hal_aravis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(seamtrack_hal_aravis PUBLIC seamtrack_hal seamtrack_config
                        PRIVATE PkgConfig::ARAVIS seamtrack_warnings)
  seamtrack_backend_status(aravis "built (aravis-0.8 ${ARAVIS_VERSION})")
else()
  seamtrack_backend_status(aravis "not built (aravis-0.8 not found: apt install libaravis-dev)")
endif()
set(SEAMTRACK_BACKEND_SUMMARY ${SEAMTRACK_BACKEND_SUMMARY} PARENT_SCOPE)
