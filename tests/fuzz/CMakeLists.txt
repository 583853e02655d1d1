# libFuzzer targets of the wire parsers (configure with clang and -DSEAMTRACK_FUZZ=ON; run
# them with tools/fuzz). Each links the parser sources directly, instrumented.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SEAMTRACK_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()
set(SEAMTRACK_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
foreach(target IN ITEMS fuzz_ur_state fuzz_generic_line)
  add_executable(${target} ${CMAKE_CURRENT_SOURCE_DIR}/${target}.cpp
                           ${PROJECT_SOURCE_DIR}/hal/tcp/tcp_protocol.cpp)
  target_compile_options(${target} PRIVATE ${SEAMTRACK_FUZZ_FLAGS} -g -O1)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${target} PRIVATE seamtrack_core seamtrack_warnings)
endforeach()
