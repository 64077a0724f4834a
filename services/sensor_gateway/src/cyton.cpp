#include "rehab/gateway/cyton.hpp"

#include <chrono>
#include <stdexcept>

namespace rehab::gateway::cyton {

double uv_per_count(int gain) {
  switch (gain) {
    case 1:
    case 2:
    case 4:
    case 6:
    case 8:
    case 12:
    case 24:
      return 4.5e6 / gain / 8388607.0;
    default:
      throw std::invalid_argument("Cyton: gain " + std::to_string(gain) +
                                  " (1, 2, 4, 6, 8, 12 or 24)");
  }
}

std::array<std::uint8_t, kPacketBytes> encode(const Packet& p) {
  std::array<std::uint8_t, kPacketBytes> b{};
  b[0] = kHeader;
  b[1] = p.counter;
  for (int ch = 0; ch < kChannels; ++ch) {
    const auto v = static_cast<std::uint32_t>(p.counts[static_cast<std::size_t>(ch)]);
    b[2 + 3 * ch] = static_cast<std::uint8_t>(v >> 16);
    b[3 + 3 * ch] = static_cast<std::uint8_t>(v >> 8);
    b[4 + 3 * ch] = static_cast<std::uint8_t>(v);
  }
  for (int i = 0; i < 6; ++i) b[26 + i] = p.aux[static_cast<std::size_t>(i)];
  b[32] = p.footer;
  return b;
}

void Parser::feed(const std::uint8_t* bytes, std::size_t n, std::vector<Packet>& out) {
  buf_.insert(buf_.end(), bytes, bytes + n);
  std::size_t i = 0;
  while (buf_.size() - i >= kPacketBytes) {
    if (buf_[i] != kHeader || (buf_[i + 32] & 0xF0) != 0xC0) {
      ++dropped_;
      ++i;
      continue;
    }
    Packet p;
    p.counter = buf_[i + 1];
    for (int ch = 0; ch < kChannels; ++ch) {
      const std::size_t k = i + 2 + 3 * static_cast<std::size_t>(ch);
      std::int32_t v = (buf_[k] << 16) | (buf_[k + 1] << 8) | buf_[k + 2];
      if (v & 0x800000) v -= 0x1000000;  // 24-bit two's complement
      p.counts[static_cast<std::size_t>(ch)] = v;
    }
    for (int a = 0; a < 6; ++a) p.aux[static_cast<std::size_t>(a)] = buf_[i + 26 + a];
    p.footer = buf_[i + 32];
    out.push_back(p);
    i += kPacketBytes;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(i));
}

CytonLink::CytonLink(CytonConfig config) : cfg_(std::move(config)) {
  if (cfg_.channels < 1 || cfg_.channels > kChannels)
    throw std::invalid_argument("Cyton: " + std::to_string(cfg_.channels) + " channels (1 to 8)");
  uv_per_count(cfg_.gain);  // throws for a gain the board does not have
}

std::vector<std::string> CytonLink::take_log() {
  std::vector<std::string> out;
  out.swap(log_);
  return out;
}

void CytonLink::on_link_open(double now_s) {
  state_ = State::kResetting;
  parser_ = Parser();
  text_.clear();
  sent_ = false;
  reconnect_ = false;
  since_s_ = now_s;
  last_counter_ = -1;
  problem_ = "resetting the board ('v')";
}

void CytonLink::on_link_closed(const std::string& why, double) {
  if (state_ != State::kDown) log_.push_back("link lost: " + why);
  state_ = State::kDown;
  problem_ = why;
}

std::vector<std::uint8_t> CytonLink::poll(double now_s) {
  if (state_ == State::kDown || reconnect_) return {};
  if (state_ == State::kResetting) {
    if (!sent_) {
      sent_ = true;
      return {'v'};
    }
    if (now_s - since_s_ > cfg_.reset_timeout_s) {
      problem_ = "the board did not answer 'v' within " +
                 std::to_string(static_cast<int>(cfg_.reset_timeout_s)) + " s";
      log_.push_back(problem_);
      reconnect_ = true;
    }
    return {};
  }
  if (state_ == State::kStarting) {
    state_ = State::kStreaming;
    last_packet_s_ = now_s;
    log_.push_back("streaming at 250 Hz (the dongle's limit), " + std::to_string(cfg_.channels) +
                   " of 8 channels, gain " + std::to_string(cfg_.gain));
    problem_.clear();
    return {'b'};
  }
  if (now_s - last_packet_s_ > cfg_.stall_s) {
    problem_ = "no packet for " +
               std::to_string(static_cast<int>((now_s - last_packet_s_) * 1000)) +
               " ms (every 4 ms expected): the link is stalled";
    log_.push_back(problem_);
    reconnect_ = true;
  }
  return {};
}

std::vector<std::uint8_t> CytonLink::next_closing_frame(double) {
  if (closed_ || state_ != State::kStreaming) return {};
  closed_ = true;
  return {'s'};
}

void CytonLink::on_bytes(const std::uint8_t* bytes, std::size_t n, double now_s) {
  if (state_ == State::kResetting) {
    text_.append(reinterpret_cast<const char*>(bytes), n);
    if (text_.find("$$$") != std::string::npos) {
      const auto first = text_.substr(0, text_.find('\n'));
      log_.push_back("board reset: " + first);
      state_ = State::kStarting;
    } else if (text_.size() > 4096) {
      text_.erase(0, text_.size() - 8);
    }
    return;
  }
  if (state_ != State::kStreaming) return;
  std::vector<Packet> packets;
  parser_.feed(bytes, n, packets);
  const double scale = uv_per_count(cfg_.gain);
  for (const auto& p : packets) {
    last_packet_s_ = now_s;
    if (last_counter_ >= 0) {
      const int step = (p.counter - last_counter_ + 256) % 256;
      if (step != 1) {
        const auto lost = static_cast<std::uint64_t>((step + 255) % 256);  // 0 for a repeat
        missing_ += lost;
        next_index_ += lost;
      }
    }
    last_counter_ = p.counter;
    Sample s;
    s.index = next_index_++;
    s.received_s = now_s;
    for (int ch = 0; ch < kChannels; ++ch)
      s.uv[static_cast<std::size_t>(ch)] =
          static_cast<float>(p.counts[static_cast<std::size_t>(ch)] * scale);
    samples_.push_back(s);
  }
}

std::vector<CytonLink::Sample> CytonLink::take_samples() {
  std::vector<Sample> out;
  out.swap(samples_);
  return out;
}

CytonEmgSource::CytonEmgSource(CytonConfig config, std::function<void(const std::string&)> log)
    : cfg_(config), link_(config) {
  const auto wall =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  serial::LinkOptions o;
  o.port = cfg_.port;
  o.line = kLine;
  o.poll_period = std::chrono::milliseconds(2);
  o.log = std::move(log);
  runner_ = std::make_unique<serial::LinkRunner>(link_, mutex_, std::move(o), [this] {
    // With the mutex held: the new samples to the queue, and whoever waits in next() woken.
    auto s = link_.take_samples();
    if (s.empty()) return;
    queue_.insert(queue_.end(), s.begin(), s.end());
    while (queue_.size() > 250 * 10) queue_.pop_front();  // at most 10 s kept for a slow reader
    cv_.notify_all();
  });
  wall_minus_steady_s_ = wall - runner_->now_s();
}

CytonEmgSource::~CytonEmgSource() { runner_.reset(); }

bool CytonEmgSource::next(SourceBlock& out, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto n = static_cast<std::size_t>(cfg_.block_samples);
  if (!cv_.wait_for(lock, timeout, [&] { return queue_.size() >= n; })) return false;
  const auto& last = queue_[n - 1];
  out.sample_rate_hz = kSampleRateHz;
  out.channels = cfg_.channels;
  out.first_index = queue_.front().index;
  // The block's first sample was acquired (n - 1) periods before its last one arrived.
  const double first_s =
      last.received_s - static_cast<double>(last.index - out.first_index) / kSampleRateHz;
  out.timestamp_ns = static_cast<std::int64_t>((first_s + wall_minus_steady_s_) * 1e9);
  out.adc_limit = static_cast<float>(4.5e6 / cfg_.gain);
  out.samples.clear();
  for (std::size_t i = 0; i < n; ++i) {
    for (int ch = 0; ch < cfg_.channels; ++ch)
      out.samples.push_back(queue_[i].uv[static_cast<std::size_t>(ch)]);
  }
  queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n));
  return true;
}

std::uint64_t CytonEmgSource::input_problems() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_.missing_samples() + link_.dropped_bytes();
}

std::string CytonEmgSource::health_detail() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string d = "cyton: " + std::to_string(link_.missing_samples()) + " samples lost, " +
                  std::to_string(link_.dropped_bytes()) + " bytes dropped";
  if (!link_.problem().empty()) d += "; " + link_.problem();
  return d;
}

}  // namespace rehab::gateway::cyton
