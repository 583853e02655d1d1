// libFuzzer target: the UR real-time state stream parser (hal/tcp/tcp_protocol.cpp).
#include "fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return seamtrack::fuzz::fuzz_ur_state(data, size);
}
