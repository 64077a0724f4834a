// Frame validation for the gateway / feature node, and the text row parser.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "rehab/dsp/frame_check.hpp"
#include "rehab/dsp/text_input.hpp"

namespace {

using rehab::dsp::FrameError;
using rehab::dsp::FrameValidator;
using rehab::dsp::LineKind;
using rehab::dsp::TextRowParser;

TEST(DspFrameCheck, FormatMismatchesAndNonFiniteAreRejected) {
  FrameValidator v(2, 1000.0);
  const std::vector<double> ok = {1, 2, 3, 4};
  EXPECT_TRUE(v.check(0, 2, 1000.0, ok.data(), 4).status.ok());
  EXPECT_EQ(v.check(1, 3, 1000.0, ok.data(), 3).status.error, FrameError::kChannelMismatch);
  EXPECT_EQ(v.check(2, 2, 1000.0, ok.data(), 3).status.error, FrameError::kChannelMismatch);
  EXPECT_EQ(v.check(3, 2, 2000.0, ok.data(), 4).status.error, FrameError::kSampleRateMismatch);
  const std::vector<double> bad = {1, 2, 3, NAN};
  const auto r = v.check(4, 2, 1000.0, bad.data(), 4);
  EXPECT_EQ(r.status.error, FrameError::kNonFinite);
  EXPECT_EQ(r.status.frame, 1u);
  EXPECT_EQ(r.status.channel, 1);
  EXPECT_EQ(r.status.message(), "non-finite sample (NaN or Inf) at frame 1, channel 2");
  EXPECT_EQ(v.frames_checked(), 5u);
  EXPECT_EQ(v.frames_rejected(), 4u);
  EXPECT_EQ(v.gaps(), 0u);
}

TEST(DspFrameCheck, SequenceGapsAreCountedNotRejected) {
  FrameValidator v(1, 200.0);
  const double x = 0.0;
  EXPECT_EQ(v.check(10, 1, 200.0, &x, 1).missing, 0u);
  EXPECT_EQ(v.check(11, 1, 200.0, &x, 1).missing, 0u);
  const auto r = v.check(15, 1, 200.0, &x, 1);
  EXPECT_TRUE(r.status.ok());
  EXPECT_EQ(r.missing, 3u);
  EXPECT_EQ(v.check(2, 1, 200.0, &x, 1).missing, 0u);  // restart of the publisher
  EXPECT_EQ(v.gaps(), 1u);
  EXPECT_EQ(v.missing_total(), 3u);
  EXPECT_THROW(FrameValidator(0, 200.0), std::invalid_argument);
  EXPECT_THROW(FrameValidator(2, 0.0), std::invalid_argument);
}

TEST(DspTextInput, LineKindsAndColumns) {
  TextRowParser p({3, 1});
  double out[8];
  EXPECT_EQ(p.parse("# header", out).kind, LineKind::kComment);
  EXPECT_EQ(p.parse("   \r", out).kind, LineKind::kBlank);
  auto r = p.parse(" 1.5, -2 , 3e2\r\n", out);
  ASSERT_EQ(r.kind, LineKind::kData);
  EXPECT_EQ(p.separator(), ',');
  EXPECT_EQ(p.output_columns(), 2);
  EXPECT_EQ(out[0], 300.0);
  EXPECT_EQ(out[1], 1.5);
  r = p.parse("1,,3", out);
  EXPECT_EQ(r.kind, LineKind::kCorrupted);
  EXPECT_EQ(r.column, 2);
  EXPECT_EQ(p.parse("1,2", out).kind, LineKind::kRagged);
  r = p.parse("1,2,inf", out);
  EXPECT_EQ(r.kind, LineKind::kNonFinite);
  EXPECT_EQ(r.column, 3);
  EXPECT_EQ(p.parse("1 2 3", out).kind, LineKind::kCorrupted);  // separator is fixed by line 1

  TextRowParser all;
  EXPECT_EQ(all.parse("4\t5\t6", out).kind, LineKind::kData);
  EXPECT_EQ(all.separator(), '\t');
  EXPECT_EQ(out[2], 6.0);
  TextRowParser spaces;
  EXPECT_EQ(spaces.parse("  7   8 ", out).kind, LineKind::kData);
  EXPECT_EQ(spaces.output_columns(), 2);
  EXPECT_EQ(out[1], 8.0);
  EXPECT_THROW(TextRowParser({0}), std::invalid_argument);
  TextRowParser missing({4});
  EXPECT_EQ(missing.parse("1,2", out).kind, LineKind::kMissingColumn);
}

}  // namespace
