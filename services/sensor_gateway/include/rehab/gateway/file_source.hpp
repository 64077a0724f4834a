// Replay of EMG recorded as text (one row per sample, one column per channel) as an EmgSource,
// paced in real time by a clock passed in, so it can be tested in virtual time.
//
// Parsing is rehab::dsp::TextRowParser's (separator detected on the first data line, '#' comments,
// blank lines, CRLF). Each replayed value is (raw − offset) × scale_uv µV. A line that is not a
// sample — a field that is not a number, a different number of fields, NaN/Inf, a missing column —
// is skipped and counted by kind; it consumes no sample index (a recording has no timing of its
// own beyond the row order), so the replayed stream stays continuous.
//
// Pacing: block k holds samples [k·B, (k+1)·B) and is released when its last sample would have
// been acquired, start + (k+1)·B / fs; its timestamp is the wall time at the start of the replay
// plus k·B / fs, so timestamps are exact multiples of the sample period whatever the scheduling.
#pragma once

#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "rehab/dsp/frame_check.hpp"
#include "rehab/dsp/text_input.hpp"
#include "rehab/gateway/gateway.hpp"

namespace rehab::gateway {

// The time base of a replay. The node passes the real clocks; tests pass a fake.
class SourceClock {
 public:
  virtual ~SourceClock() = default;
  // Monotonic time, ns: paces the replay.
  virtual std::int64_t steady_ns() = 0;
  // Wall time, ns since the epoch: stamps the blocks (source timestamps, comparable across hosts).
  virtual std::int64_t wall_ns() = 0;
  // Returns once steady_ns() >= t (or at once if it already is).
  virtual void sleep_until(std::int64_t steady_t_ns) = 0;
};

// Lines of the recording by what happened to them; cumulative over loops.
struct FileSourceCounters {
  std::uint64_t lines = 0;           // lines read
  std::uint64_t samples = 0;         // data lines replayed
  std::uint64_t comments = 0;        // '#' lines and blank lines
  std::uint64_t corrupted = 0;       // a field is not a number
  std::uint64_t ragged = 0;          // a different number of fields than the first data line
  std::uint64_t non_finite = 0;      // NaN or Inf
  std::uint64_t missing_column = 0;  // a chosen column beyond the fields of that line
  std::uint64_t loops = 0;           // times the replay went back to the start
  std::uint64_t skipped() const { return corrupted + ragged + non_finite + missing_column; }
};

class FileEmgSource : public EmgSource {
 public:
  // Opens the file and reads up to its first data line to check it: throws config::ConfigError
  // naming the file (and line) when it cannot be read, holds no sample, lacks a chosen column, or
  // its channel count differs from `expected_channels` (0: no check).
  FileEmgSource(FileSourceConfig config, SourceClock& clock, int expected_channels = 0);

  // Waits (on the clock) until the next block is due, at most `timeout`; false on timeout or at
  // the end of a recording that does not loop (then finished() is true).
  bool next(SourceBlock& out, std::chrono::milliseconds timeout) override;
  bool finished() const override { return finished_; }
  std::uint64_t input_problems() const override { return counters_.skipped(); }
  std::string health_detail() const override;

  const FileSourceCounters& counters() const { return counters_; }
  int channels() const { return channels_; }
  const FileSourceConfig& config() const { return cfg_; }
  // "file:line: why" of the most recent skipped line ("" if none).
  std::string last_skip() const;

 private:
  // Reads lines until `block_samples` samples are in `block_` or the recording ends.
  void fill_block();
  bool rewind();

  // parameters
  FileSourceConfig cfg_;
  SourceClock& clock_;
  int channels_ = 0;

  // input
  std::ifstream in_;
  dsp::TextRowParser parser_;
  std::string line_;
  std::uint64_t line_number_ = 0;
  double row_[dsp::kMaxChannels] = {};

  // state
  bool started_ = false;
  bool finished_ = false;
  std::int64_t start_steady_ns_ = 0;
  std::int64_t start_wall_ns_ = 0;
  std::uint64_t next_index_ = 0;  // sample index of the next block
  std::vector<float> block_;      // samples read ahead for the next block
  bool block_ready_ = false;
  FileSourceCounters counters_;
  std::uint64_t samples_since_rewind_ = 0;
  std::uint64_t last_skip_line_ = 0;
  dsp::LineResult last_skip_;
  bool last_skip_overflow_ = false;  // the last skip was a value too large for a float
};

}  // namespace rehab::gateway
