// Replays every file of tests/fuzz/corpus/<target>/ and tests/fuzz/regressions/<target>/
// through the fuzz targets' bodies (tests/fuzz/fuzz_targets.hpp): a crash that libFuzzer
// once found (tools/fuzz saves it under regressions/) stays fixed, in the ordinary build.
#include "../../fuzz/fuzz_targets.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::size_t replay(const std::string& target, int (*body)(const std::uint8_t*, std::size_t)) {
  std::size_t n = 0;
  for (const char* kind : {"corpus", "regressions"}) {
    const fs::path dir = fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "fuzz" / kind / target;
    if (!fs::is_directory(dir)) continue;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      SCOPED_TRACE(e.path().string());
      const auto bytes = read_all(e.path());
      body(bytes.data(), bytes.size());
      ++n;
    }
  }
  return n;
}

TEST(TcpFuzzReplay, UrStateCorpusAndRegressions) {
  EXPECT_GE(replay("fuzz_ur_state", seamtrack::fuzz::fuzz_ur_state), 1U);
}

TEST(TcpFuzzReplay, GenericLineCorpusAndRegressions) {
  EXPECT_GE(replay("fuzz_generic_line", seamtrack::fuzz::fuzz_generic_line), 1U);
}

}  // namespace
