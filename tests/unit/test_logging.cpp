#include "seamtrack/runtime/logging.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>

#include <sstream>

using namespace seamtrack::logging;

TEST(Logging, JournaldOnlyWhenJournalStreamNamesOurStderr) {
  EXPECT_EQ(choose_target(nullptr, 1, 2), Target::stderr_sink);
  EXPECT_EQ(choose_target("", 1, 2), Target::stderr_sink);
  EXPECT_EQ(choose_target("1:2", 1, 2), Target::journald);
  EXPECT_EQ(choose_target("1:3", 1, 2), Target::stderr_sink);  // inherited from a parent
  EXPECT_EQ(choose_target("garbage", 1, 2), Target::stderr_sink);
}

TEST(Logging, ParseLevel) {
  EXPECT_EQ(parse_level("debug"), spdlog::level::debug);
  EXPECT_EQ(parse_level("error"), spdlog::level::err);
  EXPECT_EQ(parse_level("off"), spdlog::level::off);
  EXPECT_FALSE(parse_level("loud").has_value());
}

TEST(Logging, RateLimiterLetsOnePerPeriodAndCountsTheRest) {
  RateLimiter rl(1.0);
  std::uint64_t s = 99;
  EXPECT_TRUE(rl.allow(0.0, s));
  EXPECT_EQ(s, 0u);
  EXPECT_FALSE(rl.allow(0.2, s));
  EXPECT_FALSE(rl.allow(0.9, s));
  EXPECT_TRUE(rl.allow(1.0, s));
  EXPECT_EQ(s, 2u);
  EXPECT_TRUE(rl.allow(5.0, s));
  EXPECT_EQ(s, 0u);
}

TEST(Logging, RtChannelFormatsWithoutAllocationTruncatesAndCountsDrops) {
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  spdlog::logger logger("t", sink);
  logger.set_pattern("%l %v");
  RtLogChannel ch("motion", 4);  // fill well past its capacity
  int accepted = 0;
  for (int i = 0; i < 100; ++i) accepted += ch.log(spdlog::level::warn, 1.5, "cycle {} late by {} us", i, 12) ? 1 : 0;
  EXPECT_LT(accepted, 100);
  EXPECT_EQ(ch.dropped(), static_cast<std::uint64_t>(100 - accepted));
  EXPECT_EQ(ch.drain(logger), static_cast<std::size_t>(accepted));
  const std::string s = out.str();
  EXPECT_NE(s.find("warning [motion] t=1.500000 cycle 0 late by 12 us"), std::string::npos) << s;
  EXPECT_NE(s.find("real-time log records dropped"), std::string::npos) << s;
  // Long messages are cut to the record size, not overflowed.
  const std::string big(1000, 'x');
  ASSERT_TRUE(ch.log(spdlog::level::info, 0, "{}", big));
  out.str("");
  ch.drain(logger);
  EXPECT_EQ(out.str().size(), std::string("info [motion] t=0.000000 ").size() + RtRecord::kTextSize + 1);
}
