// Helpers of the gateway source tests: a fake clock and generated recordings.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rehab/gateway/file_source.hpp"

namespace rehab::gateway::test {

// Virtual time: sleep_until jumps to the target and records it.
class FakeClock : public SourceClock {
 public:
  static constexpr std::int64_t kWallAtZero = 1'700'000'000'000'000'000;
  std::int64_t steady = 5'000'000'000;  // arbitrary non-zero start
  std::vector<std::int64_t> sleeps;     // targets of the sleep_until calls
  std::int64_t steady_ns() override { return steady; }
  std::int64_t wall_ns() override { return kWallAtZero + steady; }
  void sleep_until(std::int64_t t) override {
    sleeps.push_back(t);
    if (t > steady) steady = t;
  }
};

// A folder per test under the build tree, emptied when the test first asks for it.
inline std::filesystem::path work_dir() {
  static std::string current;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = std::string(info->test_suite_name()) + "." + info->name();
  const auto dir = std::filesystem::path(GATEWAY_SOURCES_WORK_DIR) / name;
  if (current != name) {
    current = name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
  }
  return dir;
}

// Writes `text` byte for byte (no newline translation) and returns the path.
inline std::string write_file(const std::string& name, const std::string& text) {
  const auto path = work_dir() / name;
  std::ofstream out(path, std::ios::binary);
  out << text;
  return path.string();
}

inline FileSourceConfig file_config(const std::string& path, double fs, int block,
                                    AtEnd at_end = AtEnd::kStop) {
  FileSourceConfig c;
  c.path = path;
  c.sample_rate_hz = fs;
  c.block_samples = block;
  c.at_end = at_end;
  return c;
}

// Every remaining block of a source that stops at its end.
inline std::vector<SourceBlock> drain(EmgSource& source) {
  std::vector<SourceBlock> blocks;
  SourceBlock b;
  while (!source.finished()) {
    if (source.next(b, std::chrono::milliseconds(1000))) blocks.push_back(b);
  }
  return blocks;
}

inline std::vector<float> concat(const std::vector<SourceBlock>& blocks) {
  std::vector<float> all;
  for (const auto& b : blocks) all.insert(all.end(), b.samples.begin(), b.samples.end());
  return all;
}

}  // namespace rehab::gateway::test
