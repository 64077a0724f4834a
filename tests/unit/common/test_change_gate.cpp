// dds::ChangeGate (common/include/rehab/common/change_gate.hpp): a status or device-link sample is
// written when what it says changed, when forced, or once the refresh period has passed since the
// last write, and skipped otherwise.
#include <gtest/gtest.h>

#include "rehab/common/change_gate.hpp"
#include "rehab/common/types.hpp"

namespace {
namespace dds = rehab::dds;
namespace msg = rehab::msg;
using std::chrono::milliseconds;

msg::StimulatorStatus status(double amplitude, std::uint64_t last_command) {
  msg::StimulatorStatus s;
  s.mode(msg::STIM_FES);
  s.armed(true);
  s.outputs().resize(2);
  s.outputs()[0].amplitude(amplitude);
  s.last_command_sequence(last_command);
  return s;
}

TEST(ChangeGate, SamePayloadIgnoresOnlyWhatAWriterFillsIn) {
  auto a = status(10, 7), b = status(10, 7);
  b.bed_id("bed-2");
  b.sequence_number(99);
  b.source_timestamp_ns(12345);
  EXPECT_TRUE(dds::same_payload(a, b));
  b.safe_reason("timeout");
  EXPECT_FALSE(dds::same_payload(a, b));
  EXPECT_FALSE(dds::same_payload(status(10, 7), status(10, 8)));
  EXPECT_FALSE(dds::same_payload(status(10, 7), status(10.5, 7)));
}

TEST(ChangeGate, WritesTheFirstAChangeAForcedOneAndARefresh) {
  dds::ChangeGate<msg::StimulatorStatus> gate(milliseconds(50));
  const auto t0 = rehab::SteadyClock::now();
  EXPECT_TRUE(gate.should_write(status(0, 1), t0));
  // Unchanged within the refresh period: skipped, whatever the writer-filled fields say.
  auto same = status(0, 1);
  same.sequence_number(5);
  EXPECT_FALSE(gate.should_write(same, t0 + milliseconds(10)));
  EXPECT_FALSE(gate.should_write(status(0, 1), t0 + milliseconds(49)));
  // A change goes out at once; so does a forced sample.
  EXPECT_TRUE(gate.should_write(status(2.5, 1), t0 + milliseconds(49)));
  EXPECT_TRUE(gate.should_write(status(2.5, 1), t0 + milliseconds(50), true));
  // The refresh counts from the last write (50 ms), not from the first.
  EXPECT_FALSE(gate.should_write(status(2.5, 1), t0 + milliseconds(99)));
  EXPECT_TRUE(gate.should_write(status(2.5, 1), t0 + milliseconds(100)));
  EXPECT_EQ(gate.written(), 4u);
  EXPECT_EQ(gate.skipped(), 3u);
}

TEST(ChangeGate, AChangeBackIsAChange) {
  // Compared with the last sample written, not the last one offered.
  dds::ChangeGate<msg::StimulatorStatus> gate(milliseconds(50));
  const auto t0 = rehab::SteadyClock::now();
  EXPECT_TRUE(gate.should_write(status(5, 1), t0));
  EXPECT_TRUE(gate.should_write(status(0, 1), t0 + milliseconds(1)));
  EXPECT_TRUE(gate.should_write(status(5, 1), t0 + milliseconds(2)));
  EXPECT_FALSE(gate.should_write(status(5, 1), t0 + milliseconds(3)));
}

}  // namespace
