#include "rehab/common/fault_hook.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <limits>
#include <mutex>
#include <sstream>
#include <thread>

#include "rehab/common/cli.hpp"
#include "rehab/common/topics.hpp"

namespace rehab::fault {
namespace {

volatile std::sig_atomic_t g_armed = 0;
std::atomic<bool> g_installed{false};
Spec g_spec;

extern "C" void on_arm(int) { g_armed = 1; }
extern "C" void on_disarm(int) { g_armed = 0; }

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
// Far outside every documented range (joint limits, amplitudes, 0..10 scales, ADC limits).
constexpr double kHuge = 1e6;

double bad(Corruption c) { return c == Corruption::kNan ? kNan : kHuge; }

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string part;
  std::istringstream in(s);
  while (std::getline(in, part, sep)) out.push_back(part);
  return out;
}

[[noreturn]] void spec_error(const std::string& spec, const std::string& why) {
  throw cli::UsageError("--fault-hook '" + spec + "': " + why);
}

// Actions run in due order (posts are nearly always in order: one delay per process).
class DelayLine {
 public:
  ~DelayLine() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  void post(const void* owner, std::chrono::steady_clock::time_point due,
            std::function<void()> action) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
    auto it = queue_.end();
    while (it != queue_.begin() && std::prev(it)->due > due) --it;
    queue_.insert(it, Item{owner, due, std::move(action)});
    cv_.notify_all();
  }
  void cancel(const void* owner) {
    std::unique_lock<std::mutex> lock(mutex_);
    queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                                [&](const Item& i) { return i.owner == owner; }),
                 queue_.end());
    cv_.wait(lock, [&] { return running_ != owner; });
  }

 private:
  struct Item {
    const void* owner;
    std::chrono::steady_clock::time_point due;
    std::function<void()> action;
  };
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      if (queue_.empty()) {
        cv_.wait(lock);
        continue;
      }
      const auto due = queue_.front().due;
      if (std::chrono::steady_clock::now() < due) {
        cv_.wait_until(lock, due);
        continue;
      }
      Item item = std::move(queue_.front());
      queue_.pop_front();
      running_ = item.owner;
      lock.unlock();
      item.action();
      lock.lock();
      running_ = nullptr;
      cv_.notify_all();
    }
  }
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Item> queue_;
  const void* running_ = nullptr;
  bool stop_ = false;
  std::thread thread_;
};

DelayLine& delay_line() {
  static DelayLine line;
  return line;
}

}  // namespace

bool is_protected(const std::string& topic) {
  static const char* const kProtected[] = {
      topics::kHeartbeat.name,     topics::kEndpointReport.name, topics::kSafetyEvents.name,
      topics::kEmergencyStop.name, topics::kSessionControl.name, topics::kSimRobotDrive.name,
      topics::kSimStimOutput.name};
  return std::any_of(std::begin(kProtected), std::end(kProtected),
                     [&](const char* p) { return topic == p; });
}

Spec parse_spec(const std::string& text) {
  Spec s;
  int kinds = 0;
  for (const auto& item : split(text, ',')) {
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const std::string value = eq == std::string::npos ? std::string() : item.substr(eq + 1);
    if (key == "delay_ms") {
      std::size_t used = 0;
      long ms = -1;
      try {
        ms = std::stol(value, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != value.size() || value.empty() || ms < 1 || ms > 10000) {
        spec_error(text, "delay_ms=" + value + " is not an integer in [1, 10000]");
      }
      s.kind = Kind::kDelay;
      s.delay = std::chrono::milliseconds(ms);
      ++kinds;
    } else if (key == "corrupt") {
      if (value != "nan" && value != "range")
        spec_error(text, "corrupt=" + value + ": allowed nan, range");
      s.kind = Kind::kCorrupt;
      s.corruption = value == "nan" ? Corruption::kNan : Corruption::kRange;
      ++kinds;
    } else if (key == "device_fault" && eq == std::string::npos) {
      s.kind = Kind::kDeviceFault;
      ++kinds;
    } else if (key == "topics" && !value.empty()) {
      for (const auto& t : split(value, '+')) {
        if (topics::find_topic(t) == nullptr) spec_error(text, "unknown topic '" + t + "'");
        if (is_protected(t))
          spec_error(text, "topic '" + t + "' is protected (never delayed or corrupted)");
        s.topics.push_back(t);
      }
    } else if (key == "armed" && eq == std::string::npos) {
      s.armed = true;
    } else {
      spec_error(text,
                 "unknown item '" + item +
                     "'; allowed delay_ms=N, corrupt=nan|range, device_fault, topics=T1+T2, armed");
    }
  }
  if (kinds != 1)
    spec_error(text, "give exactly one of delay_ms=N, corrupt=nan|range, device_fault");
  if (s.kind == Kind::kDeviceFault && !s.topics.empty())
    spec_error(text, "device_fault takes no topics");
  return s;
}

void install(const Spec& spec) {
  if (g_installed.exchange(true)) return;
  g_spec = spec;
  g_armed = spec.armed ? 1 : 0;
  struct sigaction sa {};
  sigemptyset(&sa.sa_mask);
  sa.sa_handler = on_arm;
  sigaction(SIGUSR1, &sa, nullptr);
  sa.sa_handler = on_disarm;
  sigaction(SIGUSR2, &sa, nullptr);
}

bool installed() { return g_installed.load(); }
bool armed() { return g_installed.load() && g_armed != 0; }
const Spec& spec() { return g_spec; }

bool selects(const std::string& topic) {
  if (!installed() || g_spec.kind == Kind::kDeviceFault || is_protected(topic)) return false;
  return g_spec.topics.empty() ||
         std::find(g_spec.topics.begin(), g_spec.topics.end(), topic) != g_spec.topics.end();
}

bool device_fault_armed() { return armed() && g_spec.kind == Kind::kDeviceFault; }

void post_delayed(const void* owner, std::chrono::steady_clock::time_point due,
                  std::function<void()> action) {
  delay_line().post(owner, due, std::move(action));
}
void cancel_delayed(const void* owner) {
  if (installed()) delay_line().cancel(owner);
}

// --- corruption per type -------------------------------------------------------------------------

void corrupt(msg::EmgFrame& s, Corruption c) {
  for (auto& x : s.samples_uv()) x = static_cast<float>(bad(c));
}
void corrupt(msg::EmgFeatures& s, Corruption c) {
  for (auto& n : s.normalised()) {  // documented 0..10
    n.rms(bad(c));
    n.ssi(bad(c));
    n.v_order(bad(c));
    n.log(bad(c));
  }
  for (auto& f : s.channels()) f.rms_uv(c == Corruption::kNan ? kNan : -kHuge);
}
void corrupt(msg::EmgTrigger& s, Corruption c) {
  s.threshold_uv(c == Corruption::kNan ? kNan : -kHuge);
  s.window_mean_uv(c == Corruption::kNan ? kNan : -kHuge);
  s.channel(c == Corruption::kNan ? s.channel() : 999);
}
void corrupt(msg::JointState& s, Corruption c) {
  for (auto& j : s.joints()) {
    j.position(bad(c));
    j.velocity(bad(c));
    j.torque_nm(bad(c));
  }
  s.end_effector_position_m(bad(c));
  s.end_effector_velocity_m_s(bad(c));
}
void corrupt(msg::RobotCommand& s, Corruption c) {
  if (s.target_position().empty()) s.target_position().push_back(0.0);
  for (auto& t : s.target_position()) t = bad(c);         // far beyond every joint limit
  s.speed_fraction(c == Corruption::kNan ? kNan : 50.0);  // documented 0..1
}
void corrupt(msg::RobotStatus& s, Corruption) {
  s.mode(static_cast<msg::RobotMode>(99));  // no floating-point field: an unknown mode
}
void corrupt(msg::StimulationCommand& s, Corruption c) {
  // A channel beyond any device (range) or NaN values, on top of what was commanded.
  msg::StimChannel ch;
  ch.channel(c == Corruption::kNan ? 0 : 999);
  ch.amplitude(bad(c));
  ch.frequency_hz(bad(c));
  ch.pulse_width_us(bad(c));
  for (auto& x : s.channels()) x.amplitude(bad(c));
  s.channels().push_back(ch);
}
void corrupt(msg::StimulatorStatus& s, Corruption c) {
  for (auto& o : s.outputs()) o.amplitude(bad(c));
}
void corrupt(msg::PainEstimate& s, Corruption c) {
  s.pain(bad(c));  // documented 0..10
  s.contraction(bad(c));
}
void corrupt(msg::SessionState& s, Corruption c) {
  s.pain(bad(c));
  s.emg_threshold_scale(c == Corruption::kNan ? kNan : -kHuge);
  s.session_time_s(c == Corruption::kNan ? kNan : -kHuge);
}
void corrupt(msg::SessionEvent& s, Corruption c) {
  s.session_time_s(c == Corruption::kNan ? kNan : -kHuge);
}
void corrupt(msg::RepetitionOutcome& s, Corruption c) {
  s.completion_time_s(c == Corruption::kNan ? kNan : -kHuge);
  s.range_of_motion_m(bad(c));
  s.peak_pain(bad(c));
}
void corrupt(msg::EmgRestCalibration& s, Corruption c) {
  s.mean_uv(bad(c));
  s.sd_uv(bad(c));
  s.threshold_uv(c == Corruption::kNan ? kNan : -kHuge);
}
void corrupt(msg::RestSegmentRequest& s, Corruption c) {
  s.k_sd(c == Corruption::kNan ? kNan : -kHuge);
  if (c == Corruption::kRange)
    std::swap(s.segment_start_ns(), s.segment_end_ns());  // ends before it starts
}
void corrupt(msg::SessionCalibration& s, Corruption c) {
  // The stimulator bridge takes its per-patient ceiling from this record.
  s.fes_amplitude_ma(c == Corruption::kNan ? kNan : kHuge);
  s.amplitude_ceiling_ma(c == Corruption::kNan ? kNan : kHuge);
}
void corrupt(sim::SimEmgChunk& s, Corruption c) {
  for (auto& x : s.samples_uv()) x = static_cast<float>(bad(c));
}
void corrupt(sim::SimRobotSensors& s, Corruption c) {
  for (auto& x : s.position()) x = bad(c);
  for (auto& x : s.motor_current_a()) x = bad(c);  // range: far above the safe torque
}
void corrupt(sim::SimTruth& s, Corruption c) {
  s.true_pain(bad(c));
  s.voluntary_activation(bad(c));
}

}  // namespace rehab::fault
