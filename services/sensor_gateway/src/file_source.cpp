#include "rehab/gateway/file_source.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "rehab/common/config.hpp"

namespace rehab::gateway {
namespace {

dsp::TextRowParser make_parser(const FileSourceConfig& c) {
  try {
    return dsp::TextRowParser(c.columns);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(c.path + ": " + e.what());
  }
}

[[noreturn]] void fail(const std::string& path, const std::string& why) {
  throw config::ConfigError(path + ": " + why);
}

std::int64_t sample_time_ns(std::uint64_t index, double fs) {
  return static_cast<std::int64_t>(std::llround(static_cast<long double>(index) * 1e9L / fs));
}

}  // namespace

FileEmgSource::FileEmgSource(FileSourceConfig config, SourceClock& clock, int expected_channels)
    : cfg_(std::move(config)), clock_(clock), parser_(make_parser(cfg_)) {
  if (!(cfg_.sample_rate_hz > 0) || !std::isfinite(cfg_.sample_rate_hz))
    fail(cfg_.path, "sample rate must be > 0");
  if (cfg_.block_samples < 1) fail(cfg_.path, "block_samples must be >= 1");
  if (!std::isfinite(cfg_.scale_uv) || cfg_.scale_uv == 0)
    fail(cfg_.path, "scale_uv must be finite and not 0");
  if (!std::isfinite(cfg_.offset)) fail(cfg_.path, "offset must be finite");
  if (std::filesystem::is_directory(cfg_.path))
    fail(cfg_.path, "is a folder, not an EMG recording");
  in_.open(cfg_.path, std::ios::binary);
  if (!in_) fail(cfg_.path, std::string("cannot open the EMG recording: ") + std::strerror(errno));

  // Read up to the first sample so a wrong file is a start-up error, not a silent empty replay.
  bool found = false;
  while (!found && std::getline(in_, line_)) {
    ++line_number_;
    const auto r = parser_.parse(line_, row_);
    switch (r.kind) {
      case dsp::LineKind::kData:
        found = true;
        break;
      case dsp::LineKind::kMissingColumn:
        fail(cfg_.path, "line " + std::to_string(line_number_) + ": " + dsp::describe(r, parser_));
      case dsp::LineKind::kTooManyColumns:
        fail(cfg_.path, "line " + std::to_string(line_number_) + ": " + std::to_string(r.fields) +
                            " fields, more than the " + std::to_string(dsp::kMaxChannels) +
                            " channels supported (choose some with \"columns\")");
      default:
        break;  // comments, blank lines, a header row of names: skipped in the replay too
    }
  }
  if (!found) {
    fail(cfg_.path, in_.bad() ? std::string("read error: ") + std::strerror(errno)
                              : "no samples in " + std::to_string(line_number_) +
                                    " line(s) (only comments, blank or unreadable lines)");
  }
  channels_ = parser_.output_columns();
  if (expected_channels > 0 && channels_ != expected_channels) {
    fail(cfg_.path, "line " + std::to_string(line_number_) + " has " + std::to_string(channels_) +
                        " value(s) per sample, the gateway is configured for " +
                        std::to_string(expected_channels) +
                        " channel(s) (choose columns with \"columns\")");
  }
  if (!rewind()) fail(cfg_.path, "cannot rewind the EMG recording");
  block_.reserve(static_cast<std::size_t>(cfg_.block_samples) *
                 static_cast<std::size_t>(channels_));
}

bool FileEmgSource::rewind() {
  in_.clear();
  in_.seekg(0);
  line_number_ = 0;
  samples_since_rewind_ = 0;
  return static_cast<bool>(in_);
}

void FileEmgSource::fill_block() {
  block_.clear();
  const auto nch = static_cast<std::size_t>(channels_);
  const std::size_t wanted = static_cast<std::size_t>(cfg_.block_samples) * nch;
  while (block_.size() < wanted) {
    if (!std::getline(in_, line_)) {
      // A pass without a single sample means the file changed under us: stop rather than spin.
      if (cfg_.at_end != AtEnd::kLoop || samples_since_rewind_ == 0) return;
      if (!rewind()) return;
      ++counters_.loops;
      continue;
    }
    ++line_number_;
    ++counters_.lines;
    const auto r = parser_.parse(line_, row_);
    switch (r.kind) {
      case dsp::LineKind::kData: {
        bool finite = true;
        for (std::size_t c = 0; c < nch; ++c) {
          // Finite as a double may still overflow a float once scaled.
          const auto v = static_cast<float>((row_[c] - cfg_.offset) * cfg_.scale_uv);
          finite = finite && std::isfinite(v);
          block_.push_back(v);
        }
        if (!finite) {
          block_.resize(block_.size() - nch);
          ++counters_.non_finite;
          last_skip_ = r;
          last_skip_overflow_ = true;
          last_skip_line_ = line_number_;
          break;
        }
        ++counters_.samples;
        ++samples_since_rewind_;
        break;
      }
      case dsp::LineKind::kBlank:
      case dsp::LineKind::kComment:
        ++counters_.comments;
        break;
      case dsp::LineKind::kCorrupted:
      case dsp::LineKind::kRagged:
      case dsp::LineKind::kNonFinite:
      case dsp::LineKind::kMissingColumn:
      case dsp::LineKind::kTooManyColumns:
        if (r.kind == dsp::LineKind::kCorrupted)
          ++counters_.corrupted;
        else if (r.kind == dsp::LineKind::kRagged)
          ++counters_.ragged;
        else if (r.kind == dsp::LineKind::kNonFinite)
          ++counters_.non_finite;
        else
          ++counters_.missing_column;
        last_skip_ = r;
        last_skip_overflow_ = false;
        last_skip_line_ = line_number_;
        break;
    }
  }
}

bool FileEmgSource::next(SourceBlock& out, std::chrono::milliseconds timeout) {
  if (finished_) return false;
  if (!block_ready_) {
    // Read ahead before waiting, so file I/O never delays a block past its due time.
    fill_block();
    block_ready_ = true;
  }
  if (block_.empty()) {
    finished_ = true;
    return false;
  }
  const std::int64_t now = clock_.steady_ns();
  if (!started_) {
    started_ = true;
    start_steady_ns_ = now;
    start_wall_ns_ = clock_.wall_ns();
  }
  const std::uint64_t n = block_.size() / static_cast<std::size_t>(channels_);
  const std::int64_t due = start_steady_ns_ + sample_time_ns(next_index_ + n, cfg_.sample_rate_hz);
  const std::int64_t give_up =
      now + std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
  if (due > give_up) {
    clock_.sleep_until(give_up);
    return false;
  }
  clock_.sleep_until(due);
  out.timestamp_ns = start_wall_ns_ + sample_time_ns(next_index_, cfg_.sample_rate_hz);
  out.first_index = next_index_;
  out.sample_rate_hz = cfg_.sample_rate_hz;
  out.channels = channels_;
  out.adc_limit = static_cast<float>(cfg_.adc_limit_uv);
  // Swapping keeps both buffers' capacity: after the first blocks nothing is allocated.
  out.samples.swap(block_);
  next_index_ += n;
  block_ready_ = false;
  return true;
}

std::string FileEmgSource::last_skip() const {
  if (last_skip_line_ == 0) return "";
  const std::string why = last_skip_overflow_ ? "value out of range once scaled to uV"
                                              : dsp::describe(last_skip_, parser_);
  return cfg_.path + ":" + std::to_string(last_skip_line_) + ": " + why;
}

std::string FileEmgSource::health_detail() const {
  const auto& c = counters_;
  std::string s = "file " + std::filesystem::path(cfg_.path).filename().string() + ": " +
                  std::to_string(c.samples) + " samples replayed, " + std::to_string(c.skipped()) +
                  " lines skipped";
  if (c.skipped() > 0) {
    s += " (" + std::to_string(c.corrupted) + " corrupted, " + std::to_string(c.ragged) +
         " ragged, " + std::to_string(c.non_finite) + " NaN/Inf, " +
         std::to_string(c.missing_column) + " missing column; last at line " +
         std::to_string(last_skip_line_) + ")";
  }
  if (c.loops > 0) s += ", looped " + std::to_string(c.loops) + "x";
  if (finished_) s += ", recording ended";
  return s;
}

}  // namespace rehab::gateway
