// libFuzzer target: the generic line protocol parsers and the line splitter
// (hal/tcp/tcp_protocol.cpp).
#include "fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return seamtrack::fuzz::fuzz_generic_line(data, size);
}
