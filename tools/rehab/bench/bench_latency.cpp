// `rehab bench latency`: the latency budget, measured in one run.
//
//  1. The raw Fast DDS baseline: bench_raw_pingpong (bench/latency) between two processes, with
//     opaque payloads of our messages' serialized sizes and their history depths, each topic pinged
//     as often as our system writes its stream, then every 1 ms (the middleware's best case).
//  2. Our hops, on the real services: the deployment (default: the single-host system with its
//     scripted simulated patient) is started with `rehab launch` on a private domain and bed, and a
//     read-only participant here observes it. Every hop is one-way: from the DDS source timestamp
//     of the upstream sample (taken by Fast DDS inside the writer's write()) to the DDS source
//     timestamp of the downstream sample it caused, written by another process; both on this
//     host's CLOCK_REALTIME. The baseline's one-way is measured the same way (ping write -> the
//     echo's reply write), so a hop's ratio to it is what our code adds to the middleware.
//  3. End to end: EMG sample -> stimulation command, and emergency stop -> stimulator at zero.
// What links the samples of each hop is printed in the help and written in docs/latency.md.
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <unordered_map>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/config.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/latency.hpp"
#include "rehab/common/node.hpp"

extern char** environ;

namespace rehab::bench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::int64_t dds_ns(const dds::fdds::SampleInfo& info) { return info.source_timestamp.to_ns(); }

using Stats = latency::Percentiles;
using latency::percentiles;

template <class T>
std::uint32_t serialized_size(T& sample) {
  typename TypeSupportOf<T>::type type;
  return type.getSerializedSizeProvider(&sample)() - 4;  // without the encapsulation header
}

// How often our system writes each baseline topic's stream, µs: the baseline pings each topic as
// often, since a process woken after a longer sleep answers more slowly (on this machine a 232 B
// ping-pong measured 146 µs at p50 every 1 ms, 259 µs every 50 ms).
struct StreamPeriods {
  long emg_frame = 5000, window = 50000;  // the plant's chunks; the feature service's hop
  long command =
      std::chrono::duration_cast<std::chrono::microseconds>(topics::kCommandRefreshPeriod).count();
  long estop = 0;  // the bench's own E-stop cycle
};

// Between two E-stop cycles of the bench (an engage and its reset about 1 ms apart, then this).
constexpr auto kEstopCyclePause = std::chrono::milliseconds(40);

// Read from the deployment's plant and feature service configurations.
StreamPeriods stream_periods(const std::string& deployment) {
  StreamPeriods p;
  p.estop = std::chrono::duration_cast<std::chrono::microseconds>(kEstopCyclePause).count();
  const auto dep = config::load_json_file(deployment);
  for (const auto& host : dep.at("hosts")) {
    for (const auto& svc : host.at("services")) {
      if (!svc.contains("config")) continue;
      const auto name = svc.value("name", std::string());
      if (name != "plant_simulator" && name != "feature_service") continue;
      const auto cfg = config::load_json_file(
          config::resolve_relative(deployment, svc.at("config").get<std::string>()));
      if (name == "plant_simulator" && cfg.contains("emg")) {
        const double fs = cfg["emg"].value("sample_rate_hz", 0.0);
        const int chunk = cfg["emg"].value("chunk_samples", 0);
        if (fs > 0 && chunk > 0) p.emg_frame = std::lround(chunk * 1e6 / fs);
      }
      if (name == "feature_service" && cfg.value("hop_ms", 0.0) > 0)
        p.window = std::lround(cfg.value("hop_ms", 0.0) * 1000);
    }
  }
  return p;
}

// The CPUs our EMG chain runs on: the sensor gateway's --cpus in the deployment ("" = any), which
// the baseline's processes take too, as they take its priority.
std::string chain_cpus(const std::string& deployment) {
  const auto dep = config::load_json_file(deployment);
  for (const auto& host : dep.at("hosts")) {
    for (const auto& svc : host.at("services")) {
      if (svc.value("name", std::string()) != "sensor_gateway" || !svc.contains("args")) continue;
      const auto& a = svc.at("args");
      for (std::size_t i = 0; i + 1 < a.size(); ++i) {
        if (a[i] == "--cpus") return a[i + 1].get<std::string>();
      }
    }
  }
  return "";
}

// The baseline's topics: our messages as the default deployment sends them (2 EMG channels,
// 5 samples per frame, one FES channel, one path joint), with their contracts' history depths.
// Every topic twice: at its stream's rate (as named), and every 1 ms (named "<topic>@1ms"), the
// middleware's best case, with a process that never sleeps long.
constexpr const char* kHotSuffix = "@1ms";

// One of each of our messages as the default deployment sends them (2 EMG channels, 5 samples per
// frame, one FES channel, one path joint), for their serialized sizes.
struct SampleMessages {
  sim::SimEmgChunk chunk;
  msg::EmgFrame frame;
  msg::EmgFeatures features;
  msg::PainEstimate pain;
  msg::StimulationCommand stim;
  msg::RobotCommand robot;
  msg::EmergencyStop estop;
};

SampleMessages sample_messages(const std::string& bed) {
  SampleMessages m;
  m.chunk.bed_id(bed);
  m.chunk.channel_count(2);
  m.chunk.samples_per_channel(5);
  m.chunk.samples_uv(std::vector<float>(10, 1.0f));
  m.frame.bed_id(bed);
  m.frame.channel_count(2);
  m.frame.samples_per_channel(5);
  m.frame.samples_uv(std::vector<float>(10, 1.0f));
  m.features.bed_id(bed);
  m.features.channels().resize(2);
  m.features.normalised().resize(2);
  m.pain.bed_id(bed);
  m.pain.pain_class(msg::PAIN_MODERATE);
  m.pain.top_rules().resize(6);
  m.pain.fis_hash("0123456789abcdef");
  m.stim.bed_id(bed);
  m.stim.channels().resize(1);
  m.robot.bed_id(bed);
  m.robot.target_position({0.0});
  m.estop.bed_id(bed);
  m.estop.issuer("rehab bench latency");
  m.estop.reason("latency measurement");
  return m;
}

std::string baseline_topics(const std::string& bed, const StreamPeriods& periods) {
  auto m = sample_messages(bed);
  auto& [chunk, frame, features, pain, stim, robot, estop] = m;
  // The readers' depth is the contract's; the writers' is what our writers keep (dds::writer_qos).
  const auto entry = [](const char* name, std::uint32_t size, const topics::TopicSpec& spec,
                        long period_us) {
    const auto one = [&](const std::string& n, long us) {
      return n + ":" + std::to_string(std::max<std::uint32_t>(size, 16)) + ":" +
             std::to_string(spec.qos.history_depth) + ":" +
             std::to_string(dds::writer_qos(spec.qos).history().depth) + ":" + std::to_string(us);
    };
    return one(name, period_us) + "," + one(std::string(name) + kHotSuffix, 1000);
  };
  (void)chunk;
  return entry("emg_frame", serialized_size(frame), topics::kEmgFrames, periods.emg_frame) + "," +
         entry("features", serialized_size(features), topics::kEmgFeatures, periods.window) + "," +
         entry("pain", serialized_size(pain), topics::kPainEstimate, periods.window) + "," +
         entry("stim_command", serialized_size(stim), topics::kStimCommand, periods.command) + "," +
         entry("robot_command", serialized_size(robot), topics::kRobotCommand, periods.command) +
         "," + entry("estop", serialized_size(estop), topics::kEmergencyStop, periods.estop);
}

// The raw chain (bench_raw_pingpong --chain) shaped as our EMG path: the simulated amplifier's
// chunk on its clock, then the gateway's frame (every chunk), the features, the pain estimate and
// the stimulation command (once per feature window), each stage with our message's size and depths.
std::string baseline_chain(const std::string& bed, const StreamPeriods& periods) {
  auto m = sample_messages(bed);
  auto& [chunk, frame, features, pain, stim, robot, estop] = m;
  (void)robot;
  (void)estop;
  const auto stage = [](const char* name, std::uint32_t size, const topics::TopicSpec& spec,
                        long period_us) {
    return std::string(name) + ":" + std::to_string(std::max<std::uint32_t>(size, 24)) + ":" +
           std::to_string(spec.qos.history_depth) + ":" +
           std::to_string(dds::writer_qos(spec.qos).history().depth) + ":" +
           std::to_string(period_us);
  };
  return stage("emg_chunk", serialized_size(chunk), topics::kSimEmg, periods.emg_frame) + "," +
         stage("emg_frame", serialized_size(frame), topics::kEmgFrames, periods.emg_frame) + "," +
         stage("features", serialized_size(features), topics::kEmgFeatures, periods.window) + "," +
         stage("pain", serialized_size(pain), topics::kPainEstimate, periods.window) + "," +
         stage("stim_command", serialized_size(stim), topics::kStimCommand, periods.window);
}

// A child process; stdout+stderr go to a log file.
pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(rc));
  return pid;
}

// Waits for pid up to `timeout`; returns its exit status, or -1 if it is still running.
int wait_for(pid_t pid, std::chrono::milliseconds timeout) {
  const auto end = SteadyClock::now() + timeout;
  for (;;) {
    int status = 0;
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (r < 0) return -2;
    if (SteadyClock::now() > end) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// CPU time (s) of `root` and every process descending from it, from /proc (utime + stime).
double tree_cpu_seconds(pid_t root) {
  std::map<pid_t, pid_t> parent;
  std::map<pid_t, double> cpu;
  const double tick = static_cast<double>(::sysconf(_SC_CLK_TCK));
  for (const auto& e : fs::directory_iterator("/proc")) {
    const auto name = e.path().filename().string();
    if (name.empty() || !std::isdigit(static_cast<unsigned char>(name[0]))) continue;
    std::ifstream in(e.path() / "stat");
    std::string line;
    if (!std::getline(in, line)) continue;
    const auto close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 2));
    std::string field;
    std::vector<std::string> f;
    while (rest >> field) f.push_back(field);
    if (f.size() < 13) continue;  // state ppid ... utime(12) stime(13), counted from state = 0
    const pid_t pid = static_cast<pid_t>(std::stol(name));
    parent[pid] = static_cast<pid_t>(std::stol(f[1]));
    cpu[pid] = (std::stod(f[11]) + std::stod(f[12])) / tick;
  }
  double total = 0;
  for (const auto& [pid, c] : cpu) {
    for (pid_t p = pid; p > 1; p = parent.count(p) ? parent[p] : 0) {
      if (p == root) {
        total += c;
        break;
      }
    }
  }
  return total;
}

std::string read_tail(const std::string& file, std::size_t bytes) {
  std::ifstream in(file);
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return s.size() > bytes ? s.substr(s.size() - bytes) : s;
}

// The deployment with absolute config paths and the recorder writing into `dir`.
std::string prepare_deployment(const std::string& file, const std::string& dir,
                               const std::string& session) {
  auto dep = config::load_json_file(file);
  for (auto& host : dep.at("hosts")) {
    // Services given by a command line (the console) watch the chain but are not part of it; the
    // bench measures the chain as the control loop runs it, so they are not started.
    auto& services = host.at("services");
    for (auto it = services.begin(); it != services.end();) {
      if (it->contains("config")) {
        ++it;
        continue;
      }
      std::printf("  not started in the bench: %s (not in the measured chain)\n",
                  it->value("name", "?").c_str());
      it = services.erase(it);
    }
    for (auto& s : services) {
      auto cfg = config::resolve_relative(file, s.at("config").get<std::string>());
      if (s.at("name") == "aan_coordinator" && !session.empty()) {
        auto coord = config::load_json_file(cfg);
        coord["session"] = fs::absolute(session).string();
        if (coord.contains("checkpoint_dir")) coord["checkpoint_dir"] = dir;
        const auto out = dir + "/coordinator.json";
        std::ofstream(out) << coord.dump(1);
        cfg = out;
      }
      if (s.at("name") == "session_recorder") {
        auto rec = config::load_json_file(cfg);
        rec["output_dir"] = dir;
        for (auto& m : rec["metadata_files"])
          m = config::resolve_relative(cfg, m.get<std::string>());
        const auto out = dir + "/recorder.json";
        std::ofstream(out) << rec.dump(1);
        cfg = out;
      }
      s["config"] = fs::absolute(cfg).string();
    }
  }
  // Keep the services up after the session ends (an E-stop ends it): the E-stop cycles need them.
  if (dep.contains("session")) dep["session"]["exit_when_finished"] = false;
  const auto out = dir + "/deployment.json";
  std::ofstream(out) << dep.dump(1);
  return out;
}

// One run of bench_raw_pingpong (a process of its own, which starts its echo and listeners).
struct Baseline {
  std::string json_file, log;
  pid_t pid = 0;
  int exit = -1;  // -1: still running (or not started)
  json raw;
  std::map<std::string, json> by_topic;
};

// Every baseline writer feeds `kFanout` more readers in other processes, as ours feed the recorder
// and the observer besides their consumer.
constexpr int kFanout = 2;

// Our writers' heartbeat period (dds::writer_qos), which the baseline's writers use too.
int writer_heartbeat_ms() {
  const auto qos = dds::writer_qos(topics::kStimCommand.qos);
  const auto hb = qos.reliable_writer_qos().times.heartbeatPeriod;
  return static_cast<int>(hb.seconds * 1000 + hb.nanosec / 1000000);
}

Baseline start_baseline(const std::string& exe, const std::string& topics, const std::string& chain,
                        int samples, int domain, const std::string& dir, const std::string& tag,
                        int rt_priority, const std::string& cpus) {
  Baseline b;
  b.json_file = dir + "/baseline_" + tag + ".json";
  // At the SCHED_FIFO priority (and on the CPUs) of our EMG chain, as our hops run.
  b.log = dir + "/baseline_" + tag + ".log";
  std::vector<std::string> argv{exe,
                                "--topics",
                                topics,
                                "--samples",
                                std::to_string(samples),
                                "--domain",
                                std::to_string(domain),
                                "--fanout",
                                std::to_string(kFanout),
                                "--rt-priority",
                                std::to_string(rt_priority),
                                "--heartbeat-ms",
                                std::to_string(writer_heartbeat_ms()),
                                "--json",
                                b.json_file,
                                "--dds-profiles",
                                dds::default_profiles_file(),
                                "--chain",
                                chain,
                                "--chains",
                                std::to_string(samples)};
  if (!cpus.empty()) {
    argv.push_back("--cpus");
    argv.push_back(cpus);
  }
  b.pid = spawn(argv, b.log);
  return b;
}

bool baseline_done(Baseline& b) {
  if (b.pid != 0 && b.exit == -1) b.exit = wait_for(b.pid, std::chrono::milliseconds(0));
  return b.exit != -1;
}

void finish_baseline(Baseline& b) {
  if (b.pid == 0)
    throw std::runtime_error("the baseline under load never started (the session never ran)");
  const int rc = b.exit != -1 ? b.exit : wait_for(b.pid, std::chrono::minutes(30));
  // Exit 1 with its JSON written: every figure is there, but some exchange got no answer within 1 s
  // (the table and the JSON say which topic); reported, not fatal, since the figures still compare.
  const bool lost_only = rc == 1 && fs::exists(b.json_file);
  if (lost_only)
    std::fprintf(stderr, "rehab bench latency: warning: the baseline lost samples:\n%s\n",
                 read_tail(b.log, 2000).c_str());
  else if (rc != 0 || !fs::exists(b.json_file))
    throw std::runtime_error("the baseline failed (exit " + std::to_string(rc) +
                             "): " + read_tail(b.log, 2000));
  b.raw = config::load_json_file(b.json_file);
  for (const auto& t : b.raw.at("topics")) b.by_topic[t.at("topic").get<std::string>()] = t;
}

// What the read-only participant keeps of each sample (dds: the DDS source timestamp).
// newest_ts: the acquisition time of the frame's newest sample (latency::newest_sample_ns).
struct FrameRec {
  std::int64_t source_ts, dds, newest_ts;
};  // also the plant's EMG chunks
struct FeatRec {
  std::int64_t source_ts, frame_ts, dds;
};
struct PainRec {
  std::int64_t source_ts, dds;
};
struct CmdRec {
  std::uint64_t seq;
  std::int64_t cause, dds;
};
using latency::Stamped;

class Observer {
 public:
  Observer(dds::Participant& p, std::size_t cap) : cap_(cap) {
    chunks_r_ = p.make_reader<sim::SimEmgChunk>(
        topics::kSimEmg, {[this](const sim::SimEmgChunk& c, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && chunks_.size() < cap_ * 12)
            chunks_.push_back(
                {c.source_timestamp_ns(), dds_ns(i),
                 latency::newest_sample_ns(c.source_timestamp_ns(), c.samples_per_channel(),
                                           c.sample_rate_hz())});
        }});
    frames_r_ = p.make_reader<msg::EmgFrame>(
        topics::kEmgFrames, {[this](const msg::EmgFrame& f, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && frames_.size() < cap_ * 12)
            frames_.push_back(
                {f.source_timestamp_ns(), dds_ns(i),
                 latency::newest_sample_ns(f.source_timestamp_ns(), f.samples_per_channel(),
                                           f.sample_rate_hz())});
        }});
    feats_r_ = p.make_reader<msg::EmgFeatures>(
        topics::kEmgFeatures, {[this](const msg::EmgFeatures& f, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && feats_.size() < cap_ * 2)
            feats_.push_back({f.source_timestamp_ns(), f.emg_frame_timestamp_ns(), dds_ns(i)});
        }});
    pain_r_ = p.make_reader<msg::PainEstimate>(
        topics::kPainEstimate, {[this](const msg::PainEstimate& e, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && pain_.size() < cap_ * 2)
            pain_.push_back({e.source_timestamp_ns(), dds_ns(i)});
        }});
    stim_cmd_r_ = p.make_reader<msg::StimulationCommand>(
        topics::kStimCommand, {[this](const msg::StimulationCommand& c, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && stim_cmd_.size() < cap_ * 8)
            stim_cmd_.push_back({c.sequence_number(), c.cause_timestamp_ns(), dds_ns(i)});
        }});
    robot_cmd_r_ = p.make_reader<msg::RobotCommand>(
        topics::kRobotCommand, {[this](const msg::RobotCommand& c, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && robot_cmd_.size() < cap_ * 8)
            robot_cmd_.push_back({c.sequence_number(), 0, dds_ns(i)});
        }});
    stim_st_r_ = p.make_reader<msg::StimulatorStatus>(
        topics::kStimStatus, {[this](const msg::StimulatorStatus& s, const auto& i) {
          bool zero = s.estop_latched();
          released_ = !s.estop_latched();
          for (const auto& o : s.outputs()) zero = zero && o.amplitude() == 0.0;
          {
            std::lock_guard<std::mutex> l(m_);
            if ((running_ || estop_phase_) && stim_st_.size() < cap_ * 24)
              stim_st_.push_back({s.last_command_sequence(), dds_ns(i)});
            if (zero && dds_ns(i) > estop_ts_) estop_seen_ = dds_ns(i);
            stim_status_seen_ = true;
          }
          cv_.notify_all();
        }});
    robot_st_r_ = p.make_reader<msg::RobotStatus>(
        topics::kRobotStatus, {[this](const msg::RobotStatus& s, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (running_ && robot_st_.size() < cap_ * 24)
            robot_st_.push_back({s.last_command_sequence(), dds_ns(i)});
        }});
    // Our own E-stops, delivered in-process: their DDS write timestamps.
    estop_r_ = p.make_reader<msg::EmergencyStop>(
        topics::kEmergencyStop, {[this](const msg::EmergencyStop& e, const auto& i) {
          std::lock_guard<std::mutex> l(m_);
          if (e.engaged() && e.source_timestamp_ns() == estop_ts_) estop_dds_ = dds_ns(i);
        }});
    state_r_ = p.make_reader<msg::SessionState>(topics::kSessionState,
                                                {[this](const msg::SessionState& s, const auto&) {
                                                  std::lock_guard<std::mutex> l(m_);
                                                  phase_ = s.phase();
                                                  state_seen_ = true;
                                                }});
  }
  std::mutex m_;
  std::condition_variable cv_;
  std::size_t cap_;
  bool running_ = false, estop_phase_ = false, stim_status_seen_ = false, state_seen_ = false,
       released_ = true;
  msg::SessionPhase phase_ = msg::PHASE_IDLE;
  std::int64_t estop_ts_ = 0, estop_dds_ = 0, estop_seen_ = 0;
  std::vector<FrameRec> chunks_, frames_;
  std::vector<FeatRec> feats_;
  std::vector<PainRec> pain_;
  std::vector<CmdRec> stim_cmd_, robot_cmd_;
  std::vector<Stamped> stim_st_, robot_st_;

 private:
  std::unique_ptr<dds::Reader<sim::SimEmgChunk>> chunks_r_;
  std::unique_ptr<dds::Reader<msg::EmgFrame>> frames_r_;
  std::unique_ptr<dds::Reader<msg::EmgFeatures>> feats_r_;
  std::unique_ptr<dds::Reader<msg::PainEstimate>> pain_r_;
  std::unique_ptr<dds::Reader<msg::StimulationCommand>> stim_cmd_r_;
  std::unique_ptr<dds::Reader<msg::RobotCommand>> robot_cmd_r_;
  std::unique_ptr<dds::Reader<msg::StimulatorStatus>> stim_st_r_;
  std::unique_ptr<dds::Reader<msg::RobotStatus>> robot_st_r_;
  std::unique_ptr<dds::Reader<msg::EmergencyStop>> estop_r_;
  std::unique_ptr<dds::Reader<msg::SessionState>> state_r_;
};

// One EMG sample -> stimulation command chain and its five parts (ns): the simulated amplifier,
// plant->gateway, gateway->feature, feature->fuzzy, fuzzy->coordinator; they add up to `total`.
struct ChainParts {
  std::int64_t total;
  std::array<std::int64_t, 5> part;
};
constexpr std::array<const char*, 5> kChainPartNames = {
    "amplifier", "plant->gateway", "gateway->feature", "feature->fuzzy", "fuzzy->coordinator"};

// Where the tail goes: the mean of each part over the slowest 1 % of chains (at least one), next to
// its median over all of them. Printed, and returned for the JSON.
json print_tail_attribution(std::vector<ChainParts> chains) {
  if (chains.empty()) return json::object();
  std::sort(chains.begin(), chains.end(),
            [](const ChainParts& a, const ChainParts& b) { return a.total > b.total; });
  const std::size_t slow = std::max<std::size_t>(1, chains.size() / 100);
  std::printf(
      "  EMG sample->stim command, slowest %zu of %zu chains: mean of each part (us) | median over "
      "all\n",
      slow, chains.size());
  json out = {{"chains", chains.size()}, {"slowest", slow}, {"parts", json::array()}};
  for (std::size_t k = 0; k < kChainPartNames.size(); ++k) {
    double mean = 0;
    for (std::size_t i = 0; i < slow; ++i) mean += static_cast<double>(chains[i].part[k]) / 1e3;
    mean /= static_cast<double>(slow);
    std::vector<std::int64_t> all;
    for (const auto& c : chains) all.push_back(c.part[k]);
    std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2),
                     all.end());
    const double median = static_cast<double>(all[all.size() / 2]) / 1e3;
    std::printf("    %-24s %9.1f | %9.1f\n", kChainPartNames[k], mean, median);
    out["parts"].push_back(
        {{"part", kChainPartNames[k]}, {"slowest_mean_us", mean}, {"median_us", median}});
  }
  return out;
}

struct Hop {
  std::string name, link, baseline_topic;
  Stats stats;
  std::vector<std::string>
      baseline_chain;  // baseline topics whose one-ways the hop is compared with
};

int run_security_ab(int argc, char** argv, int pairs);
double ratio_of(double x, double y) { return y > 0 ? x / y : 0.0; }

int run_latency(int argc, char** argv) {
  cli::ArgParser args(
      "rehab bench latency",
      "The latency budget in one run: a raw Fast DDS ping-pong with our message sizes and QoS\n"
      "(the baseline; each topic at its stream's rate, then every 1 ms), then each hop of ours on "
      "the real services (the deployment started with\n"
      "`rehab launch` on a private domain, observed read-only), then end to end. Hops (one-way, "
      "DDS\n"
      "write timestamp upstream -> DDS write timestamp of the sample it caused):\n"
      "  gateway->feature    EMG frame -> the feature window it completed "
      "(emg_frame_timestamp_ns)\n"
      "  feature->fuzzy      features -> pain estimate with the same source_timestamp_ns\n"
      "  fuzzy->coordinator  pain estimate -> stimulation command with cause_timestamp_ns = its "
      "source ts\n"
      "  coordinator->stim   stimulation command -> first stimulator status with "
      "last_command_sequence = it\n"
      "  coordinator->robot  robot command -> first robot status with last_command_sequence = it\n"
      "  EMG->stim command   newest sample of the EMG frame completing the window -> the command\n"
      "  estop->stim zero    E-stop source timestamp -> first status with every channel at 0 "
      "(E-stop reason)\n"
      "Prints p50/p99/p99.9/max and each hop's ratio to the baseline, the EMG path against a raw\n"
      "chain of its shape (a timer and 4 relay processes, bench_raw_pingpong --chain), and where "
      "the\n"
      "slowest 1 % of those paths spent their time; never fails on time.\n"
      "Exit 1 when a figure could not be measured.");
  args.option("--samples", "N",
              "pain estimates to observe in the running session (bounds every hop)",
              std::string("600"));
  args.option("--baseline-samples", "N",
              "ping-pong exchanges per baseline topic (each topic as often as\n"
              "our system writes it, then every 1 ms: 600 take about 2 min)",
              std::string("600"));
  args.option("--estops", "N", "emergency stop / reset cycles", std::string("100"));
  args.option("--deployment", "FILE", "deployment to start",
              std::string(REHAB_BENCH_DEFAULT_DEPLOYMENT));
  args.option("--session", "FILE",
              "the coordinator's session instead of the deployment's (e.g. one without\n"
              "calibration, so that the hops are collected sooner)");
  args.option("--domain", "N", "DDS domain (default: 100 + pid % 100)");
  args.option(
      "--baseline-domain", "N",
      "DDS domain of the baseline (default: the session's + 1). Apart from\n"
      "the session's, so that the baseline's participants coming and going never enter the\n"
      "services' discovery");
  args.option("--bed", "ID", "bed id (default: bench<pid>)");
  args.option("--rt-priority", "N",
              "SCHED_FIFO priority of the baseline's processes (0: normal); the\n"
              "default deployment runs the EMG chain at 15",
              std::string("15"));
  args.option("--baseline-cpus", "LIST",
              "CPUs of the baseline's processes (default: those of the\n"
              "deployment's sensor gateway, --cpus, as our EMG chain runs; none: any)");
  args.option("--timeout-s", "S", "give up collecting after this long", std::string("300"));
  args.option("--json", "FILE", "write every figure as JSON");
  args.option(
      "--keep", "DIR",
      "keep logs, baseline JSON and the recording in DIR (default: a temporary folder, removed)");
  args.flag("--insecure",
            "run the system in the unsecured development mode (no DDS Security, this host only)");
  args.option(
      "--security-ab", "N",
      "N pairs of whole runs, the secured default and --insecure alternately (each a\n"
      "`rehab bench latency` of its own with these options), then each hop's p50/p99 and the\n"
      "services' CPU secured against unsecured, pair by pair and their median");
  if (!args.parse(argc, argv)) return 0;
  if (args.has("--security-ab"))
    return run_security_ab(argc, argv, args.get_int("--security-ab", 1, 100));
  const bool insecure = args.get_flag("--insecure");
  const auto samples = static_cast<std::size_t>(args.get_int("--samples", 10, 1000000));
  const int baseline_samples = args.get_int("--baseline-samples", 10, 1000000);
  const int estops = args.get_int("--estops", 1, 10000);
  const int timeout_s = args.get_int("--timeout-s", 10, 86400);
  const int rt_priority = args.get_int("--rt-priority", 0, 99);
  const int domain = args.has("--domain") ? args.get_int("--domain", 0, 232)
                                          : 100 + static_cast<int>(::getpid() % 100);
  const int baseline_domain = args.has("--baseline-domain")
                                  ? args.get_int("--baseline-domain", 0, 232)
                                  : (domain < 232 ? domain + 1 : domain - 1);
  if (baseline_domain == domain)
    throw cli::UsageError("--baseline-domain: must differ from the session's domain " +
                          std::to_string(domain));
  const std::string bed =
      args.has("--bed") ? args.get("--bed") : "bench" + std::to_string(::getpid());
  const auto deployment = args.get("--deployment");
  if (!fs::exists(deployment)) throw cli::UsageError("--deployment: file not found: " + deployment);

  std::error_code ec;
  const auto bin = fs::read_symlink("/proc/self/exe", ec).parent_path();
  const auto pingpong = (bin / "bench_raw_pingpong").string();
  if (!fs::exists(pingpong))
    throw std::runtime_error("bench_raw_pingpong not found beside rehab (" + pingpong +
                             "); build it");
  std::string dir = args.has("--keep") ? args.get("--keep") : std::string();
  const bool remove_dir = dir.empty();
  if (dir.empty()) {
    char tmpl[] = "/tmp/rehab-bench-latency-XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) throw std::runtime_error("cannot create a temporary folder");
    dir = tmpl;
  }
  fs::create_directories(dir);

  // 1. Baseline, alone on this side of the machine.
  std::fprintf(stderr, "[1/3] raw Fast DDS baseline (%d exchanges per topic, domain %d)...\n",
               baseline_samples, baseline_domain);
  const auto topics_arg = baseline_topics(bed, stream_periods(deployment));
  const auto chain_arg = baseline_chain(bed, stream_periods(deployment));
  auto baseline_cpus =
      args.has("--baseline-cpus") ? args.get("--baseline-cpus") : chain_cpus(deployment);
  if (baseline_cpus == "none") baseline_cpus.clear();
  if (!baseline_cpus.empty()) {
    node::parse_cpu_list(baseline_cpus,
                         static_cast<int>(std::max(1L, ::sysconf(_SC_NPROCESSORS_CONF))));
    std::fprintf(stderr, "      baseline on CPUs %s, as the deployment's EMG chain\n",
                 baseline_cpus.c_str());
  }
  Baseline quiet = start_baseline(pingpong, topics_arg, chain_arg, baseline_samples,
                                  baseline_domain, dir, "quiet", rt_priority, baseline_cpus);
  finish_baseline(quiet);
  std::fputs(read_tail(quiet.log, 4000).c_str(), stderr);
  // ... and again while our system runs, so that it meets the same load as our hops.
  Baseline loaded;

  // 2. Our system, observed.
  std::fprintf(stderr, "[2/3] starting %s on domain %d, bed %s...\n", deployment.c_str(), domain,
               bed.c_str());
  const auto dep = prepare_deployment(deployment, dir, args.get("--session"));
  dds::ParticipantOptions po;
  po.domain_id = domain;
  po.bed_id = bed;
  po.name = "bench_latency_observer";
  po.insecure = insecure;
  if (!insecure) {
    // The bed's identities (and this observer's: the bed's therapist station, which writes the
    // E-stops and asks the coordinator to release them) before anything starts.
    const pid_t issue =
        spawn({(bin / "rehab").string(), "security", "deployment", dep, "--bed", bed},
              dir + "/security.log");
    if (wait_for(issue, std::chrono::seconds(60)) != 0) {
      throw std::runtime_error("rehab security deployment failed: " +
                               read_tail(dir + "/security.log", 2000));
    }
    po.identity = "therapist." + bed;
  }
  dds::Participant participant(po);
  Observer obs(participant, samples);
  auto estop_writer = participant.make_writer<msg::EmergencyStop>(topics::kEmergencyStop);
  auto control_writer = participant.make_writer<msg::SessionControl>(topics::kSessionControl);
  std::vector<std::string> launch_argv{(bin / "rehab").string(), "launch", dep, "--domain",
                                       std::to_string(domain),   "--bed",  bed};
  if (insecure) launch_argv.push_back("--insecure");
  const pid_t launcher = spawn(launch_argv, dir + "/launch.log");
  // The services' CPU over the collection window (the launcher and every process under it).
  double cpu_start_s = 0, cpu_end_s = 0;
  auto cpu_start_t = SteadyClock::now(), cpu_end_t = SteadyClock::now();
  int rc = 0;
  json out;
  try {
    const auto deadline = SteadyClock::now() + std::chrono::seconds(timeout_s);
    bool running = false, collected = false;
    const bool tty = ::isatty(2) != 0;
    int ticks = 0;
    for (;;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
      std::size_t n_pain = 0, n_feat = 0, n_frames = 0, n_cmd = 0;
      {
        std::lock_guard<std::mutex> l(obs.m_);
        if (!obs.running_ && !collected && obs.phase_ == msg::PHASE_RUNNING) {
          obs.running_ = running = true;
          cpu_start_s = tree_cpu_seconds(launcher);
          cpu_start_t = SteadyClock::now();
        }
        // Our hops first, then the baseline while our system still runs: each meets our system's
        // load, and neither the other's (the baseline's processes run at our EMG chain's priority).
        if (obs.running_ && obs.pain_.size() >= samples) {
          obs.running_ = false;
          collected = true;
          cpu_end_s = tree_cpu_seconds(launcher);
          cpu_end_t = SteadyClock::now();
        }
        if (collected && loaded.pid == 0) {
          std::fprintf(stderr,
                       "\n  our hops collected; the baseline again, while our system runs...\n");
          loaded = start_baseline(pingpong, topics_arg, chain_arg, baseline_samples,
                                  baseline_domain, dir, "loaded", rt_priority, baseline_cpus);
        }
        n_pain = obs.pain_.size();
        n_feat = obs.feats_.size();
        n_frames = obs.frames_.size();
        n_cmd = obs.stim_cmd_.size();
      }
      // One line every 2 s (rewritten in place on a terminal).
      if (++ticks % 8 == 0) {
        std::fprintf(stderr, "%s  %s: frames %zu, features %zu, pain %zu/%zu, stim commands %zu%s",
                     tty ? "\r" : "",
                     collected ? "baseline running; collected"
                     : running ? "collecting"
                               : "waiting for the session to run",
                     n_frames, n_feat, n_pain, samples, n_cmd, tty ? "   " : "\n");
      }
      if (collected && baseline_done(loaded)) break;
      if (wait_for(launcher, std::chrono::milliseconds(0)) != -1)
        throw std::runtime_error("rehab launch exited early: " +
                                 read_tail(dir + "/launch.log", 3000));
      if (SteadyClock::now() > deadline) {
        std::fprintf(stderr, "\n  timeout after %d s: figures from what was collected\n",
                     timeout_s);
        rc = 1;
        break;
      }
    }
    std::fprintf(stderr, "\n");
    {
      std::lock_guard<std::mutex> l(obs.m_);
      obs.running_ = false;
    }
    finish_baseline(loaded);
    // 3. Emergency stop -> stimulator at zero, `estops` times.
    std::fprintf(stderr, "[3/3] %d emergency stop / reset cycles...\n", estops);
    // Synchronous publishing delivers on the writing thread: write the E-stops from a thread at the
    // baseline's priority, so that a preemption of this process is not counted as our latency.
    if (rt_priority > 0) {
      sched_param sp{};
      sp.sched_priority = rt_priority;
      if (const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); err != 0)
        std::fprintf(stderr, "  SCHED_FIFO %d for the E-stop writer not set: %s\n", rt_priority,
                     std::strerror(err));
    }
    estop_writer->wait_for_matched(2, std::chrono::seconds(10));
    std::this_thread::sleep_for(
        std::chrono::milliseconds(300));  // discovery of the status readers settles
    std::vector<std::int64_t> estop_ns;
    msg::EmergencyStop e;
    e.issuer("rehab bench latency");
    e.reason("latency measurement");
    for (int k = 0; k < estops; ++k) {
      const std::int64_t ts = now_ns();
      {
        std::lock_guard<std::mutex> l(obs.m_);
        obs.estop_ts_ = ts;
        obs.estop_seen_ = 0;
        obs.estop_dds_ = 0;
        obs.estop_phase_ = true;
      }
      e.engaged(true);
      e.source_timestamp_ns(ts);
      estop_writer->write(e);
      {
        std::unique_lock<std::mutex> l(obs.m_);
        // From the E-stop's DDS write timestamp, as every other hop (its source timestamp, taken
        // just before write(), would also count a preemption of this process in between).
        if (obs.cv_.wait_for(l, std::chrono::seconds(2), [&] { return obs.estop_seen_ != 0; }))
          estop_ns.push_back(obs.estop_seen_ - (obs.estop_dds_ != 0 ? obs.estop_dds_ : ts));
      }
      // The bridges take a reset from their coordinator only: ask it, and wait until released.
      {
        std::lock_guard<std::mutex> l(obs.m_);
        obs.released_ = false;
      }
      msg::SessionControl release;
      release.command(msg::CMD_RELEASE_ESTOP);
      release.issuer("rehab bench latency");
      control_writer->write(release);
      {
        std::unique_lock<std::mutex> l(obs.m_);
        obs.cv_.wait_for(l, std::chrono::seconds(2), [&] { return obs.released_; });
      }
      std::this_thread::sleep_for(kEstopCyclePause);
      if (::isatty(2) != 0) std::fprintf(stderr, "\r  %d/%d", k + 1, estops);
    }
    std::fprintf(stderr, "\n");

    // Figures.
    std::lock_guard<std::mutex> l(obs.m_);
    std::unordered_map<std::int64_t, std::int64_t> frame_dds, frame_newest, feat_dds, feat_frame_ts,
        pain_dds;
    for (const auto& f : obs.frames_) {
      frame_dds.emplace(f.source_ts, f.dds);
      frame_newest.emplace(f.source_ts, f.newest_ts);
    }
    for (const auto& f : obs.feats_) {
      feat_dds.emplace(f.source_ts, f.dds);
      feat_frame_ts.emplace(f.source_ts, f.frame_ts);
    }
    for (const auto& p : obs.pain_) pain_dds.emplace(p.source_ts, p.dds);
    std::vector<std::int64_t> a2p, p2g, g2f, f2z, z2c, e2e;
    std::vector<ChainParts> e2e_parts;  // the same chains, hop by hop (where the chunk was seen)
    std::unordered_map<std::int64_t, std::int64_t> chunk_dds;
    {
      for (const auto& c : obs.chunks_) {
        chunk_dds.emplace(c.source_ts, c.dds);
        a2p.push_back(c.dds - c.newest_ts);
      }
      for (const auto& f : obs.frames_) {
        const auto it = chunk_dds.find(f.source_ts);
        if (it != chunk_dds.end()) p2g.push_back(f.dds - it->second);
      }
    }
    for (const auto& f : obs.feats_) {
      const auto it = frame_dds.find(f.frame_ts);
      if (it != frame_dds.end()) g2f.push_back(f.dds - it->second);
    }
    for (const auto& p : obs.pain_) {
      const auto it = feat_dds.find(p.source_ts);
      if (it != feat_dds.end()) f2z.push_back(p.dds - it->second);
    }
    for (const auto& c : obs.stim_cmd_) {
      if (c.cause == 0) continue;
      const auto it = pain_dds.find(c.cause);
      if (it == pain_dds.end()) continue;  // caused by a trigger or an E-stop
      z2c.push_back(c.dds - it->second);
      const auto fr = feat_frame_ts.find(c.cause);
      if (fr == feat_frame_ts.end()) continue;
      const auto newest = frame_newest.find(fr->second);
      if (newest == frame_newest.end()) continue;
      e2e.push_back(c.dds - newest->second);
      const auto chunk = chunk_dds.find(fr->second);
      if (chunk == chunk_dds.end()) continue;
      const std::int64_t frame_w = frame_dds.at(fr->second), feat_w = feat_dds.at(c.cause);
      e2e_parts.push_back(
          {c.dds - newest->second,
           {chunk->second - newest->second, frame_w - chunk->second, feat_w - frame_w,
            pain_dds.at(c.cause) - feat_w, c.dds - pain_dds.at(c.cause)}});
    }
    const auto commands = [](const std::vector<CmdRec>& v) {
      std::vector<Stamped> out;
      for (const auto& c : v) out.push_back({c.seq, c.dds});
      return out;
    };
    const auto c2s = latency::command_to_status(commands(obs.stim_cmd_), obs.stim_st_);
    const auto c2r = latency::command_to_status(commands(obs.robot_cmd_), obs.robot_st_);

    std::vector<Hop> hops = {
        {"amplifier (simulated)",
         "newest sample's acquisition (plant's clock) -> SimEmgChunk written: the simulated "
         "device, part of EMG sample->stim command",
         "",
         percentiles(a2p),
         {}},
        {"plant->gateway",
         "EmgFrame.source_timestamp_ns = SimEmgChunk.source_timestamp_ns (first frame of a chunk)",
         "emg_frame",
         percentiles(p2g),
         {"emg_frame"}},
        {"gateway->feature",
         "EmgFeatures.emg_frame_timestamp_ns = EmgFrame.source_timestamp_ns",
         "emg_frame",
         percentiles(g2f),
         {"emg_frame"}},
        {"feature->fuzzy",
         "PainEstimate.source_timestamp_ns = EmgFeatures.source_timestamp_ns",
         "features",
         percentiles(f2z),
         {"features"}},
        {"fuzzy->coordinator",
         "StimulationCommand.cause_timestamp_ns = PainEstimate.source_timestamp_ns",
         "pain",
         percentiles(z2c),
         {"pain"}},
        {"coordinator->stim",
         "first StimulatorStatus.last_command_sequence = StimulationCommand.sequence_number",
         "stim_command",
         percentiles(c2s),
         {"stim_command"}},
        {"coordinator->robot",
         "first RobotStatus.last_command_sequence = RobotCommand.sequence_number",
         "robot_command",
         percentiles(c2r),
         {"robot_command"}},
        {"EMG sample->stim command",
         "acquisition of the newest sample of the frame that completed the window "
         "(EmgFrame.source_timestamp_ns + (samples_per_channel - 1) / fs, plant's clock) -> "
         "StimulationCommand via the chain above",
         "",
         percentiles(e2e),
         {"emg_frame", "emg_frame", "features", "pain"}},
        {"estop->stim zero",
         "EmergencyStop.source_timestamp_ns -> first StimulatorStatus, E-stop reason, every "
         "channel 0",
         "",
         percentiles(estop_ns),
         {"estop"}},
    };
    std::printf(
        "\nlatency budget in one run (us; one-way = DDS write upstream -> DDS write of what it "
        "caused)\n");
    std::printf("  %-26s %6s %9s %9s %9s %9s | %7s %7s | %7s %7s\n", "", "n", "p50", "p99", "p99.9",
                "max", "x p50", "x p99", "x p50", "x p99");
    for (const auto* b : {&quiet, &loaded}) {
      std::printf(
          "  raw Fast DDS baseline, %s (%d extra readers per writer, SCHED_FIFO %d, CPUs %s):\n",
          b == &quiet ? "before our system started" : "while our system ran", kFanout, rt_priority,
          baseline_cpus.empty() ? "any" : baseline_cpus.c_str());
      for (const auto& [name, t] : b->by_topic) {
        const auto w = latency::from_json(t.at("one_way"));
        std::printf("    %-24s %6zu %9.1f %9.1f %9.1f %9.1f | %u B, depth %d/%d, every %g ms\n",
                    name.c_str(), w.count, w.p50, w.p99, w.p999, w.max,
                    t.at("bytes").get<unsigned>(), t.at("depth").get<int>(),
                    t.value("writer_depth", t.at("depth").get<int>()),
                    t.value("period_us", 0) / 1000.0);
      }
      if (b->raw.contains("chain")) {
        const auto& c = b->raw.at("chain");
        const auto w = latency::from_json(c.at("from_deadline"));
        std::printf(
            "    %-24s %6zu %9.1f %9.1f %9.1f %9.1f | deadline -> %d relays' writes (as amplifier "
            "... coordinator)\n",
            "chain", w.count, w.p50, w.p99, w.p999, w.max, c.at("relays").get<int>());
      }
    }
    std::printf(
        "  our hops: ratios to the baseline measured while our system ran, at our streams' rates | "
        "every 1 ms:\n");
    json jhops = json::array();
    for (const auto& h : hops) {
      // The sum over the hop's baseline chain, p50 and p99: (baseline, suffix) -> figures.
      const auto chain = [&](const Baseline& base, const std::string& suffix) {
        Stats sum;
        for (const auto& c : h.baseline_chain) {
          const auto w = latency::from_json(base.by_topic.at(c + suffix).at("one_way"));
          sum.p50 += w.p50;
          sum.p99 += w.p99;
        }
        return sum;
      };
      const Stats b = chain(loaded, ""), bh = chain(loaded, kHotSuffix), q = chain(quiet, ""),
                  qh = chain(quiet, kHotSuffix);
      const auto ratio = [](double x, double y) { return y > 0 ? x / y : 0.0; };
      const double r50 = ratio(h.stats.p50, b.p50), r99 = ratio(h.stats.p99, b.p99);
      const double h50 = ratio(h.stats.p50, bh.p50), h99 = ratio(h.stats.p99, bh.p99);
      if (h.baseline_chain.empty()) {
        std::printf("    %-24s %6zu %9.1f %9.1f %9.1f %9.1f |       -       - |       -       -\n",
                    h.name.c_str(), h.stats.count, h.stats.p50, h.stats.p99, h.stats.p999,
                    h.stats.max);
      } else {
        std::printf("    %-24s %6zu %9.1f %9.1f %9.1f %9.1f | %6.2fx %6.2fx | %6.2fx %6.2fx\n",
                    h.name.c_str(), h.stats.count, h.stats.p50, h.stats.p99, h.stats.p999,
                    h.stats.max, r50, r99, h50, h99);
      }
      if (h.stats.count == 0) rc = 1;
      jhops.push_back({{"hop", h.name},
                       {"link", h.link},
                       {"latency", latency::to_json(h.stats)},
                       {"baseline_chain", h.baseline_chain},
                       {"baseline_loaded_p50_us", b.p50},
                       {"baseline_loaded_p99_us", b.p99},
                       {"ratio_p50", r50},
                       {"ratio_p99", r99},
                       {"baseline_loaded_1ms_p50_us", bh.p50},
                       {"baseline_loaded_1ms_p99_us", bh.p99},
                       {"ratio_1ms_p50", h50},
                       {"ratio_1ms_p99", h99},
                       {"baseline_quiet_p50_us", q.p50},
                       {"baseline_quiet_p99_us", q.p99},
                       {"ratio_quiet_p50", ratio(h.stats.p50, q.p50)},
                       {"ratio_quiet_p99", ratio(h.stats.p99, q.p99)},
                       {"ratio_quiet_1ms_p50", ratio(h.stats.p50, qh.p50)},
                       {"ratio_quiet_1ms_p99", ratio(h.stats.p99, qh.p99)}});
    }
    const auto stats_of = [&](const char* name) -> const Stats& {
      for (const auto& h : hops)
        if (h.name == name) return h.stats;
      throw std::logic_error(std::string("no hop ") + name);
    };
    // The whole path against the raw chain of the same shape, run in the same baseline processes.
    json vs_chain = json::object();
    {
      const auto& e = stats_of("EMG sample->stim command");
      const auto ratio = [](double x, double y) { return y > 0 ? x / y : 0.0; };
      std::printf(
          "  EMG sample->stim command against the raw chain (timer + 4 relays, nothing of ours):");
      for (const auto* b : {&loaded, &quiet}) {
        if (!b->raw.contains("chain")) continue;
        const auto w = latency::from_json(b->raw.at("chain").at("from_deadline"));
        const char* tag = b == &loaded ? "while our system ran" : "before";
        std::printf(" %s %.2fx p50 %.2fx p99%s", tag, ratio(e.p50, w.p50), ratio(e.p99, w.p99),
                    b == &loaded ? ";" : "\n");
        vs_chain[b == &loaded ? "loaded" : "quiet"] = {{"chain_p50_us", w.p50},
                                                       {"chain_p99_us", w.p99},
                                                       {"ratio_p50", ratio(e.p50, w.p50)},
                                                       {"ratio_p99", ratio(e.p99, w.p99)}};
      }
    }
    const json tail = print_tail_attribution(e2e_parts);
    const auto& e2s = stats_of("EMG sample->stim command");
    const auto& es = stats_of("estop->stim zero");
    std::printf(
        "  targets: each hop <= 1.10x at p50 and <= 1.25x at p99; EMG sample->stim command %.2f ms "
        "at p99\n"
        "  (target 2 ms); estop->stim zero %.2f ms at p99 (target 5 ms). A hop is compared with "
        "the baseline\n"
        "  one-way of its upstream topic, an end-to-end path with the sum over its DDS hops.\n",
        e2s.p99 / 1000, es.p99 / 1000);
    const double window_s = std::chrono::duration<double>(cpu_end_t - cpu_start_t).count();
    const double cores = window_s > 0 ? (cpu_end_s - cpu_start_s) / window_s : 0;
    std::printf("  the services' CPU while the hops were collected: %.3f cores over %.1f s (%s)\n",
                cores, window_s, insecure ? "unsecured development mode" : "DDS Security on");
    out = {{"benchmark", "rehab_bench_latency"},
           {"domain", domain},
           {"baseline_domain", baseline_domain},
           {"bed", bed},
           {"security", insecure ? "off (--insecure)" : "on"},
           {"services_cpu_cores", cores},
           {"cpu_window_s", window_s},
           {"deployment", deployment},
           {"baseline_rt_priority", rt_priority},
           {"baseline_cpus", baseline_cpus.empty() ? "any" : baseline_cpus},
           {"baseline_quiet", quiet.raw},
           {"baseline_loaded", loaded.raw},
           {"hops", jhops},
           {"emg_to_stim_tail", tail},
           {"emg_to_stim_vs_raw_chain", vs_chain},
           {"complete", rc == 0}};
  } catch (...) {
    ::kill(launcher, SIGINT);
    if (wait_for(launcher, std::chrono::seconds(30)) == -1) ::kill(launcher, SIGKILL);
    wait_for(launcher, std::chrono::seconds(5));
    throw;
  }
  ::kill(launcher, SIGINT);
  if (wait_for(launcher, std::chrono::seconds(30)) == -1) {
    std::fprintf(stderr, "rehab launch did not stop within 30 s; killed\n");
    ::kill(launcher, SIGKILL);
    wait_for(launcher, std::chrono::seconds(5));
  }
  if (args.has("--json")) {
    std::ofstream f(args.get("--json"));
    f << out.dump(2) << "\n";
    if (!f) throw std::runtime_error("cannot write " + args.get("--json"));
  }
  if (remove_dir) fs::remove_all(dir, ec);
  return rc;
}

// --security-ab N: whole runs of this benchmark, secured and unsecured alternately, compared.
int run_security_ab(int argc, char** argv, int pairs) {
  std::error_code ec;
  const auto self = fs::read_symlink("/proc/self/exe", ec).string();
  char tmpl[] = "/tmp/rehab-bench-security-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) throw std::runtime_error("cannot create a temporary folder");
  const std::string dir = tmpl;
  std::vector<std::string> passed;
  std::string json_out;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--security-ab" || a == "--json") {
      if (a == "--json" && i + 1 < argc) json_out = argv[i + 1];
      ++i;
      continue;
    }
    if (a.rfind("--security-ab=", 0) == 0 || a == "--insecure") continue;
    if (a.rfind("--json=", 0) == 0) {
      json_out = a.substr(7);
      continue;
    }
    passed.push_back(a);
  }
  std::vector<std::pair<json, json>> runs;  // (secured, unsecured)
  for (int k = 0; k < pairs; ++k) {
    json both[2];
    // Alternate which goes first, so a drift of the machine's load favours neither.
    for (int j = 0; j < 2; ++j) {
      const bool insecure = (j == 0) == (k % 2 == 1);
      const auto file =
          dir + "/run" + std::to_string(k) + (insecure ? "-insecure" : "-secure") + ".json";
      std::vector<std::string> cmd{self, "bench", "latency", "--json", file};
      cmd.insert(cmd.end(), passed.begin(), passed.end());
      if (insecure) cmd.push_back("--insecure");
      std::fprintf(stderr, "[security A/B %d/%d] %s\n", k + 1, pairs,
                   insecure ? "unsecured (--insecure)" : "secured");
      const pid_t pid = spawn(
          cmd, dir + "/run" + std::to_string(k) + (insecure ? "-insecure" : "-secure") + ".log");
      wait_for(pid, std::chrono::hours(2));
      std::ifstream in(file);
      if (!in)
        throw std::runtime_error("run " + std::to_string(k) + " wrote no JSON: " +
                                 read_tail(dir + "/run" + std::to_string(k) +
                                               (insecure ? "-insecure" : "-secure") + ".log",
                                           3000));
      both[insecure ? 1 : 0] = json::parse(in);
    }
    runs.emplace_back(both[0], both[1]);
  }
  std::printf(
      "\nDDS Security on against the unsecured development mode, %d run pairs (us; ratio "
      "secured/unsecured)\n",
      pairs);
  std::printf("  %-26s %9s %9s %9s %9s | %7s %7s\n", "", "on p50", "off p50", "on p99", "off p99",
              "x p50", "x p99");
  json table = json::array();
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
  };
  for (const auto& hop : runs.front().first.at("hops")) {
    const auto name = hop.at("hop").get<std::string>();
    std::vector<double> r50, r99, on50, off50, on99, off99;
    for (const auto& [on, off] : runs) {
      const auto find = [&](const json& r) -> const json* {
        for (const auto& h : r.at("hops")) {
          if (h.at("hop") == name) return &h.at("latency");
        }
        return nullptr;
      };
      const auto* a = find(on);
      const auto* b = find(off);
      if (a == nullptr || b == nullptr) continue;
      on50.push_back(a->at("p50_us"));
      off50.push_back(b->at("p50_us"));
      on99.push_back(a->at("p99_us"));
      off99.push_back(b->at("p99_us"));
      r50.push_back(ratio_of(on50.back(), off50.back()));
      r99.push_back(ratio_of(on99.back(), off99.back()));
    }
    std::printf("  %-26s %9.1f %9.1f %9.1f %9.1f | %6.2fx %6.2fx\n", name.c_str(), median(on50),
                median(off50), median(on99), median(off99), median(r50), median(r99));
    table.push_back({{"hop", name},
                     {"on_p50_us", on50},
                     {"off_p50_us", off50},
                     {"on_p99_us", on99},
                     {"off_p99_us", off99},
                     {"ratio_p50_median", median(r50)},
                     {"ratio_p99_median", median(r99)}});
  }
  std::vector<double> cpu_on, cpu_off, cpu_ratio;
  for (const auto& [on, off] : runs) {
    cpu_on.push_back(on.value("services_cpu_cores", 0.0));
    cpu_off.push_back(off.value("services_cpu_cores", 0.0));
    cpu_ratio.push_back(ratio_of(cpu_on.back(), cpu_off.back()));
  }
  std::printf("  %-26s %9.3f %9.3f %19s | %6.2fx   (cores, median of the pairs)\n", "services' CPU",
              median(cpu_on), median(cpu_off), "", median(cpu_ratio));
  if (!json_out.empty()) {
    std::ofstream f(json_out);
    f << json{{"benchmark", "rehab_bench_latency_security_ab"},
              {"pairs", pairs},
              {"hops", table},
              {"cpu_on_cores", cpu_on},
              {"cpu_off_cores", cpu_off},
              {"cpu_ratio", cpu_ratio},
              {"runs",
               [&] {
                 json r = json::array();
                 for (const auto& [on, off] : runs) r.push_back({{"on", on}, {"off", off}});
                 return r;
               }()}}
             .dump(2)
      << "\n";
  }
  fs::remove_all(dir, ec);
  return 0;
}

const char* kHelp =
    "usage: rehab bench <benchmark> [options]\n\n"
    "  latency   the latency budget: raw Fast DDS baseline, each hop of ours, end to end\n\n"
    "'rehab bench <benchmark> --help' describes one.\n";

}  // namespace

int cli_main(int argc, char** argv) {
  // argv[0] = "bench"
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::fputs(kHelp, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string what = argv[1];
  if (what == "latency")
    return cli::guarded_main("rehab bench latency",
                             [&] { return run_latency(argc - 1, argv + 1); });
  std::fprintf(stderr, "rehab bench: unknown benchmark '%s'\n%s", what.c_str(), kHelp);
  return 2;
}

}  // namespace rehab::bench
