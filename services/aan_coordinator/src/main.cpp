// aan_coordinator: runs the session protocol (rehab_session) over DDS. Commands the robot and
// stimulator bridges on every decision input (pain estimate, EMG trigger, E-stop) and at 50 Hz,
// publishes session state, the audit trail and per-repetition outcomes, takes therapist commands,
// and keeps the system watchdog: a required service that stops reporting (or reports a fault) is
// a safety stop.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "rehab/common/access.hpp"
#include "rehab/common/config.hpp"
#include "rehab/common/node.hpp"
#include "rehab/session/commands.hpp"
#include "rehab/session/input_watch.hpp"
#include "rehab/session/session.hpp"

namespace rehab {
namespace {

using session::to_msg;  // the robot's and the stimulator's modes (commands.hpp)

struct CoordinatorConfig {
  std::string session_file;
  double robot_max_speed = 0;  // m/s at speed_fraction 1 (the robot bridge's joint 0 max_speed)
  double path_scale = 1;       // end-effector m per unit of joint 0 (the robot bridge's path_scale)
  std::vector<std::string> required_services;
  double service_timeout_s = 0;  // heartbeat silence that counts as a lost service
  double arm_window_s = 0;       // how long commands carry arm=true after start/resume/reset
  double input_timeout_s =
      0;  // silence of a decision input (features, pain) that stops the session
  std::string checkpoint_dir;  // where the session's progress is kept (empty: not kept)
};

CoordinatorConfig load_coordinator_config(const std::string& file) {
  const auto json = config::load_json_file(file);
  config::JsonObject root(json, file);
  CoordinatorConfig c;
  c.session_file = config::resolve_relative(file, root.string("session"));
  c.robot_max_speed = root.number("robot_max_speed", 1e-6, 10);
  c.path_scale = root.optional_number("path_scale", 1e-6, 10).value_or(1.0);
  c.required_services = root.strings("required_services", 0, 16);
  // An empty list would switch the watchdog off without a word.
  if (c.required_services.empty()) {
    root.fail("required_services",
              "empty: the watchdog would supervise nothing (list the services a session "
              "needs, e.g. the sensor gateway and both bridges)");
  }
  for (std::size_t i = 0; i < c.required_services.size(); ++i) {
    const auto& name = c.required_services[i];
    const auto* role = access::find_role(name);
    if (role == nullptr || !role->service || name == "aan_coordinator") {
      root.fail("required_services", "entry " + std::to_string(i) + " '" + name +
                                         "' is not one of the services the coordinator supervises");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (c.required_services[j] == name)
        root.fail("required_services", "'" + name + "' listed twice");
    }
  }
  c.service_timeout_s = root.number("service_timeout_ms", 100, 10000) / 1000.0;
  c.arm_window_s = root.number("arm_window_ms", 20, 2000) / 1000.0;
  c.input_timeout_s = root.number("input_timeout_ms", 20, 2000) / 1000.0;
  if (auto dir = root.optional_string("checkpoint_dir")) {
    c.checkpoint_dir = config::resolve_relative(file, *dir);
    if (const auto problem = config::writable_folder_problem(c.checkpoint_dir); !problem.empty()) {
      root.fail("checkpoint_dir", problem + " (crash recovery needs it)");
    }
  }
  root.finish();
  return c;
}

msg::StimActivation to_msg(session::StimActivation a) {
  return a == session::StimActivation::kManual ? msg::STIM_ACTIVATION_MANUAL
                                               : msg::STIM_ACTIVATION_AUTOMATIC;
}

session::StimMode from_msg(msg::StimMode m) {
  switch (m) {
    case msg::STIM_FES:
      return session::StimMode::kFes;
    case msg::STIM_PAIN_RELIEF:
      return session::StimMode::kPainRelief;
    case msg::STIM_MASSAGE:
      return session::StimMode::kMassage;
    case msg::STIM_RELAX:
      return session::StimMode::kRelax;
    case msg::STIM_OFF:
      break;
  }
  return session::StimMode::kOff;
}

msg::AanState to_msg(session::AanState s) {
  switch (s) {
    case session::AanState::kVol:
      return msg::AAN_VOL;
    case session::AanState::kFesTrig:
      return msg::AAN_FES_TRIG;
    case session::AanState::kFesAuto:
      return msg::AAN_FES_AUTO;
    case session::AanState::kFesMech:
      return msg::AAN_FES_MECH;
  }
  return msg::AAN_NONE;
}

msg::SessionPhase to_msg(session::Phase p) {
  switch (p) {
    case session::Phase::kIdle:
      return msg::PHASE_IDLE;
    case session::Phase::kRunning:
      return msg::PHASE_RUNNING;
    case session::Phase::kReturning:
      return msg::PHASE_RETURNING;
    case session::Phase::kPaused:
      return msg::PHASE_PAUSED;
    case session::Phase::kFinished:
      return msg::PHASE_FINISHED;
    case session::Phase::kStopped:
      return msg::PHASE_STOPPED;
    case session::Phase::kEstopped:
      return msg::PHASE_ESTOPPED;
    case session::Phase::kFaulted:
      return msg::PHASE_FAULTED;
    case session::Phase::kCalibrating:
      return msg::PHASE_CALIBRATING;
    case session::Phase::kCalibrationFailed:
      return msg::PHASE_CALIBRATION_FAILED;
  }
  return msg::PHASE_IDLE;
}

msg::SessionEventKind to_msg(session::EventKind k) {
  using K = session::EventKind;
  switch (k) {
    case K::kSessionStarted:
      return msg::EVENT_SESSION_STARTED;
    case K::kRepetitionStarted:
      return msg::EVENT_REPETITION_STARTED;
    case K::kStateTransition:
      return msg::EVENT_STATE_CHANGED;
    case K::kRepetitionCompleted:
    case K::kRepetitionInterrupted:
      return msg::EVENT_REPETITION_ENDED;
    case K::kCommand:
    case K::kCommandRejected:
    case K::kParameterChanged:
      return msg::EVENT_COMMAND;
    case K::kSessionFinished:
      return msg::EVENT_SESSION_ENDED;
    case K::kEmergencyStop:
    case K::kFault:
      return msg::EVENT_SAFETY_STOP;
    case K::kCalibration:
      return msg::EVENT_CALIBRATION;
    case K::kCalibrationFailed:
      return msg::EVENT_CALIBRATION_FAILED;
    default:
      break;
  }
  return msg::EVENT_INFO;
}

std::optional<session::Command> to_command(const msg::SessionControl& c) {
  using session::Command;
  switch (c.command()) {
    case msg::CMD_START:
      return Command::start();
    case msg::CMD_PAUSE:
      return Command::pause();
    case msg::CMD_RESUME:
      return Command::resume();
    case msg::CMD_STOP:
      return Command::stop();
    case msg::CMD_ESTOP:
      return Command::emergency_stop();
    case msg::CMD_RESET_ESTOP:
      return Command::reset_emergency_stop();
    case msg::CMD_SET_VELOCITY_THRESHOLD_MM_S:
      return Command::set_velocity_threshold_mm_s(c.value());
    case msg::CMD_SET_WAIT_LIMIT_S:
      return Command::set_wait_limit_s(c.value());
    case msg::CMD_SET_EMG_THRESHOLD_SCALE:
      return Command::set_emg_threshold_scale(c.value());
    case msg::CMD_SET_PAIN_THRESHOLD:
      return Command::set_pain_threshold(c.value());
    case msg::CMD_SET_MANUAL_STIM_MODE:
      return Command::set_manual_stim_mode(from_msg(c.stim_mode()));
    case msg::CMD_CALIBRATE:
      return Command::calibrate();
    case msg::CMD_SET_STIM_ACTIVATION:
      return Command::set_stim_activation(c.stim_activation() == msg::STIM_ACTIVATION_MANUAL
                                              ? session::StimActivation::kManual
                                              : session::StimActivation::kAutomatic);
    case msg::CMD_RELEASE_ESTOP:
      return std::nullopt;  // the node's own (it holds the bed's latched stop)
  }
  return std::nullopt;
}

msg::ControlCommand to_msg(session::CommandKind k) {
  using K = session::CommandKind;
  switch (k) {
    case K::kStart:
      return msg::CMD_START;
    case K::kPause:
      return msg::CMD_PAUSE;
    case K::kResume:
      return msg::CMD_RESUME;
    case K::kStop:
      return msg::CMD_STOP;
    case K::kEmergencyStop:
      return msg::CMD_ESTOP;
    case K::kResetEmergencyStop:
      return msg::CMD_RESET_ESTOP;
    case K::kSetVelocityThreshold:
      return msg::CMD_SET_VELOCITY_THRESHOLD_MM_S;
    case K::kSetWaitLimit:
      return msg::CMD_SET_WAIT_LIMIT_S;
    case K::kSetEmgThresholdScale:
      return msg::CMD_SET_EMG_THRESHOLD_SCALE;
    case K::kSetPainThreshold:
      return msg::CMD_SET_PAIN_THRESHOLD;
    case K::kSetManualStimMode:
      return msg::CMD_SET_MANUAL_STIM_MODE;
    case K::kCalibrate:
      return msg::CMD_CALIBRATE;
    case K::kSetStimActivation:
      return msg::CMD_SET_STIM_ACTIVATION;
  }
  return msg::CMD_START;
}

double or_minus_one(double v) { return std::isfinite(v) ? v : -1.0; }

msg::CalibrationStatus to_msg(session::CalibrationStatus s) {
  switch (s) {
    case session::CalibrationStatus::kNotRun:
      return msg::CALIBRATION_NOT_RUN;
    case session::CalibrationStatus::kRest:
      return msg::CALIBRATION_REST;
    case session::CalibrationStatus::kFes:
      return msg::CALIBRATION_FES;
    case session::CalibrationStatus::kSucceeded:
      return msg::CALIBRATION_SUCCEEDED;
    case session::CalibrationStatus::kFailed:
      return msg::CALIBRATION_FAILED;
  }
  return msg::CALIBRATION_NOT_RUN;
}

session::RestResult from_msg(const msg::EmgRestCalibration& m) {
  session::RestResult r;
  r.request_id = m.request_id();
  r.valid = m.valid();
  r.reason = m.reason();
  r.mean_uv = m.mean_uv();
  r.sd_uv = m.sd_uv();
  r.threshold_uv = m.threshold_uv();
  r.k_sd = m.k_sd();
  r.duration_s = m.duration_s();
  r.samples = m.samples();
  r.expected_samples = m.expected_samples();
  return r;
}

// The calibration record as published (recorded, and read by the stimulator bridge for the
// per-patient ceiling of the FES channels).
msg::SessionCalibration to_msg(const session::CalibrationRecord& r,
                               const session::SessionConfig& c) {
  msg::SessionCalibration m;
  m.calibration(static_cast<std::uint32_t>(r.calibration));
  m.status(to_msg(r.status));
  m.reason(r.reason);
  m.rest_valid(r.rest_valid);
  m.rest_start_s(or_minus_one(r.rest_start_t_s));
  m.rest_duration_s(r.rest.duration_s);
  m.rest_samples(r.rest.samples);
  m.k_sd(c.emg_trigger.k_sd);
  m.emg_mean_uv(or_minus_one(r.rest.mean_uv));
  m.emg_sd_uv(or_minus_one(r.rest.sd_uv));
  m.emg_threshold_uv(or_minus_one(r.rest.threshold_uv));
  m.resistance_level(c.robot.resistance_level);
  m.amplitude_start_ma(c.calibration.fes_amplitude_start_ma);
  m.amplitude_step_ma(c.calibration.fes_amplitude_step_ma);
  m.amplitude_max_ma(c.calibration.fes_tolerance_ma);
  for (const auto& a : r.attempts) {
    msg::FesCalibrationAttempt x;
    x.attempt(static_cast<std::uint32_t>(a.attempt));
    x.amplitude_ma(a.amplitude_ma);
    x.reached_position_m(a.reached_position_m);
    x.completed(a.completed);
    x.duration_s(a.duration_s);
    m.attempts().push_back(x);
  }
  m.fes_amplitude_ma(r.fes_amplitude_ma);
  for (const auto& ch : c.fes_channels)
    m.fes_channels().push_back(static_cast<std::uint16_t>(ch.channel - 1));
  m.amplitude_ceiling_ma(r.ceiling_ma);
  return m;
}

// --- Checkpoint: the session's progress in a file, so that a coordinator restarted by the
// launcher (same launch: REHAB_LAUNCH_ID) continues the session paused instead of losing it.
// Written on every change (write to a temporary file, fsync, rename: a crash leaves either the old
// or the new file, never a torn one).

constexpr const char* kCheckpointFormat = "rehab-session-checkpoint";

const char* stim_mode_name(session::StimMode m) { return session::to_string(m); }

std::optional<session::StimMode> stim_mode_from(const std::string& name) {
  for (auto m : {session::StimMode::kOff, session::StimMode::kFes, session::StimMode::kPainRelief,
                 session::StimMode::kMassage, session::StimMode::kRelax}) {
    if (name == session::to_string(m)) return m;
  }
  return std::nullopt;
}

std::optional<session::Protocol> protocol_from(const std::string& name) {
  for (auto p : {session::Protocol::kAan, session::Protocol::kOscs, session::Protocol::kHybrid}) {
    if (name == session::to_string(p)) return p;
  }
  return std::nullopt;
}

nlohmann::json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json checkpoint_json(const session::SessionProgress& p, const std::string& bed,
                               const std::string& launch_id, const std::string& session_file) {
  nlohmann::json j = {
      {"format", kCheckpointFormat},
      {"version", 1},
      {"bed", bed},
      {"launch_id", launch_id},
      {"session_file", session_file},
      {"protocol", session::to_string(p.protocol)},
      {"exercise", p.exercise},
      {"repetitions_total", p.repetitions_total},
      {"completed", p.completed},
      {"in_progress", p.in_progress},
      {"velocity_threshold_m_s", finite_or_null(p.velocity_threshold_m_s)},
      {"wait_limit_s", finite_or_null(p.wait_limit_s)},
      {"emg_threshold_scale", finite_or_null(p.emg_threshold_scale)},
      {"pain_threshold", finite_or_null(p.pain_threshold)},
      {"manual_mode", stim_mode_name(p.manual_mode)},
      {"stim_activation",
       p.activation ? nlohmann::json(session::to_string(*p.activation)) : nlohmann::json()},
      {"calibrated", p.calibrated}};
  if (p.calibrated) {
    const auto& c = p.calibration;
    nlohmann::json attempts = nlohmann::json::array();
    for (const auto& a : c.attempts) {
      attempts.push_back({{"attempt", a.attempt},
                          {"amplitude_ma", a.amplitude_ma},
                          {"reached_position_m", a.reached_position_m},
                          {"completed", a.completed},
                          {"duration_s", a.duration_s}});
    }
    j["calibration"] = {{"calibration", c.calibration},
                        {"reason", c.reason},
                        {"rest_valid", c.rest_valid},
                        {"emg_mean_uv", finite_or_null(c.rest.mean_uv)},
                        {"emg_sd_uv", finite_or_null(c.rest.sd_uv)},
                        {"emg_threshold_uv", finite_or_null(c.rest.threshold_uv)},
                        {"k_sd", finite_or_null(c.rest.k_sd)},
                        {"rest_duration_s", c.rest.duration_s},
                        {"rest_samples", c.rest.samples},
                        {"attempts", attempts},
                        {"fes_amplitude_ma", c.fes_amplitude_ma},
                        {"ceiling_ma", c.ceiling_ma}};
  }
  return j;
}

// Strict: a key missing or of the wrong type is an error naming it (the file is then set aside).
session::SessionProgress progress_from(const nlohmann::json& j, const std::string& file) {
  const auto need = [&](const nlohmann::json& o, const char* key) -> const nlohmann::json& {
    if (!o.is_object() || !o.contains(key))
      throw std::runtime_error(file + ": checkpoint key '" + key + "' missing");
    return o.at(key);
  };
  const auto number = [&](const nlohmann::json& o, const char* key) {
    const auto& v = need(o, key);
    if (v.is_null()) return session::kNoTime;
    if (!v.is_number())
      throw std::runtime_error(file + ": checkpoint key '" + key + "' is not a number");
    return v.get<double>();
  };
  const auto integer = [&](const nlohmann::json& o, const char* key) {
    const auto& v = need(o, key);
    if (!v.is_number_integer())
      throw std::runtime_error(file + ": checkpoint key '" + key + "' is not an integer");
    return v.get<long long>();
  };
  const auto boolean = [&](const nlohmann::json& o, const char* key) {
    const auto& v = need(o, key);
    if (!v.is_boolean())
      throw std::runtime_error(file + ": checkpoint key '" + key + "' is not true/false");
    return v.get<bool>();
  };
  const auto text = [&](const nlohmann::json& o, const char* key) {
    const auto& v = need(o, key);
    if (!v.is_string())
      throw std::runtime_error(file + ": checkpoint key '" + key + "' is not a string");
    return v.get<std::string>();
  };
  if (text(j, "format") != kCheckpointFormat || integer(j, "version") != 1) {
    throw std::runtime_error(file + ": not a version 1 " + kCheckpointFormat);
  }
  session::SessionProgress p;
  const auto protocol = protocol_from(text(j, "protocol"));
  if (!protocol)
    throw std::runtime_error(file + ": checkpoint protocol '" + text(j, "protocol") + "' unknown");
  p.protocol = *protocol;
  p.exercise = text(j, "exercise");
  p.repetitions_total = static_cast<int>(integer(j, "repetitions_total"));
  p.completed = static_cast<int>(integer(j, "completed"));
  p.in_progress = boolean(j, "in_progress");
  p.velocity_threshold_m_s = number(j, "velocity_threshold_m_s");
  p.wait_limit_s = number(j, "wait_limit_s");
  p.emg_threshold_scale = number(j, "emg_threshold_scale");
  p.pain_threshold = number(j, "pain_threshold");
  const auto mode = stim_mode_from(text(j, "manual_mode"));
  if (!mode)
    throw std::runtime_error(file + ": checkpoint manual_mode '" + text(j, "manual_mode") +
                             "' unknown");
  p.manual_mode = *mode;
  // (absent from checkpoints written before the therapist could switch it: the configuration's)
  if (j.contains("stim_activation") && !j.at("stim_activation").is_null()) {
    const auto a = text(j, "stim_activation");
    if (a == "manual")
      p.activation = session::StimActivation::kManual;
    else if (a == "automatic")
      p.activation = session::StimActivation::kAutomatic;
    else
      throw std::runtime_error(file + ": checkpoint stim_activation '" + a +
                               "' is not manual or automatic");
  }
  p.calibrated = boolean(j, "calibrated");
  if (p.calibrated) {
    const auto& c = need(j, "calibration");
    auto& r = p.calibration;
    r.calibration = static_cast<int>(integer(c, "calibration"));
    r.status = session::CalibrationStatus::kSucceeded;
    r.reason = text(c, "reason");
    r.rest_valid = boolean(c, "rest_valid");
    r.rest.valid = r.rest_valid;
    r.rest.mean_uv = number(c, "emg_mean_uv");
    r.rest.sd_uv = number(c, "emg_sd_uv");
    r.rest.threshold_uv = number(c, "emg_threshold_uv");
    r.rest.k_sd = number(c, "k_sd");
    r.rest.duration_s = number(c, "rest_duration_s");
    r.rest.samples = static_cast<std::uint64_t>(integer(c, "rest_samples"));
    for (const auto& a : need(c, "attempts")) {
      session::FesAttempt x;
      x.attempt = static_cast<int>(integer(a, "attempt"));
      x.amplitude_ma = number(a, "amplitude_ma");
      x.reached_position_m = number(a, "reached_position_m");
      x.completed = boolean(a, "completed");
      x.duration_s = number(a, "duration_s");
      r.attempts.push_back(x);
    }
    r.fes_amplitude_ma = number(c, "fes_amplitude_ma");
    r.ceiling_ma = number(c, "ceiling_ma");
  }
  return p;
}

bool same_progress(const session::SessionProgress& a, const session::SessionProgress& b) {
  const auto same = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  return a.completed == b.completed && a.in_progress == b.in_progress &&
         same(a.velocity_threshold_m_s, b.velocity_threshold_m_s) &&
         same(a.wait_limit_s, b.wait_limit_s) &&
         same(a.emg_threshold_scale, b.emg_threshold_scale) &&
         same(a.pain_threshold, b.pain_threshold) && a.manual_mode == b.manual_mode &&
         a.activation == b.activation && a.calibrated == b.calibrated &&
         a.calibration.revision == b.calibration.revision;
}

// Atomic replace of `file` by `text`; false (errno set) when any step fails.
bool write_file_atomically(const std::string& file, const std::string& text) {
  const std::string tmp = file + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) return false;
  if (::rename(tmp.c_str(), file.c_str()) != 0) return false;
  const auto dir = std::filesystem::path(file).parent_path();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

// Writes the checkpoint on a thread of its own (fsync takes milliseconds; the 50 Hz command
// refresh must not wait for it). Only the latest text is written; the destructor writes what is
// pending and joins.
class CheckpointWriter {
 public:
  CheckpointWriter(std::string file, std::shared_ptr<spdlog::logger> log)
      : file_(std::move(file)), log_(std::move(log)) {
    if (!file_.empty()) thread_ = std::thread([this] { run(); });
  }
  ~CheckpointWriter() {
    if (!thread_.joinable()) return;
    {
      std::lock_guard<std::mutex> l(mutex_);
      stop_ = true;
    }
    cv_.notify_one();
    thread_.join();
  }
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;
  // Returns the revision of this text; done() reaches it once it was written (or the write failed,
  // which is logged).
  std::uint64_t submit(std::string text) {
    std::uint64_t revision;
    {
      std::lock_guard<std::mutex> l(mutex_);
      pending_ = std::move(text);
      revision = ++submitted_;
    }
    cv_.notify_one();
    return revision;
  }
  std::uint64_t done() const { return file_.empty() ? submitted_.load() : done_.load(); }
  // Why the latest checkpoint could not be written ("" when it was): crash recovery is off then.
  std::string problem() {
    std::lock_guard<std::mutex> l(mutex_);
    return problem_;
  }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return stop_ || !pending_.empty(); });
      if (pending_.empty()) return;  // stopping, nothing left
      const std::string text = std::move(pending_);
      pending_.clear();
      const std::uint64_t revision = submitted_.load();
      lock.unlock();
      const bool ok = write_file_atomically(file_, text);
      const std::string why = ok ? std::string() : std::strerror(errno);
      if (!ok) log_->error("checkpoint {} not written: {}", file_, why);
      done_ = revision;
      lock.lock();
      problem_ = why;  // the latest write's: a freed disk clears it
    }
  }
  std::string file_;
  std::shared_ptr<spdlog::logger> log_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::string pending_;
  std::string problem_;
  std::atomic<std::uint64_t> submitted_{0}, done_{0};
  bool stop_ = false;
  std::thread thread_;
};

int run(int argc, char** argv) {
  cli::ArgParser args("aan_coordinator",
                      "Session coordinator: assist-as-needed / OSCS / hybrid protocols, therapist\n"
                      "commands, system watchdog; commands the robot and stimulator bridges.");
  node::add_service_options(args, true);
  args.flag(
      "--resume",
      "continue the session of this bed's checkpoint even if an earlier launch wrote it (by\n"
      "default only a checkpoint of this launch, REHAB_LAUNCH_ID, is continued: a coordinator\n"
      "restarted by the launcher); the session then waits paused for the therapist's resume");
  if (!args.parse(argc, argv)) return 0;
  const auto file = args.get("--config");
  const auto cfg = load_coordinator_config(file);
  auto scfg = session::load_session_config(cfg.session_file);
  if (node::check_only(args, file)) return 0;
  auto log = node::make_logger("aan_coordinator", args.get("--log-level"));
  node::install_signal_handlers();
  node::apply_rt_priority(args, *log);  // before the participant: the DDS threads inherit it

  session::Session sess(scfg);
  dds::Participant participant(node::participant_options(args, "aan_coordinator"));
  node::HealthReporter health(participant, "aan_coordinator");
  const std::int64_t epoch_ns = now_ns();
  const auto session_time = [&](std::int64_t ns) {
    return static_cast<double>(ns - epoch_ns) * 1e-9;
  };

  std::mutex mutex;
  session::SessionInputs inputs;
  bool robot_armed = false, stim_armed = false;
  bool was_armed_once = false, stim_was_armed_once = false;
  session::ArmWindow arm_window(cfg.arm_window_s);
  const session::CommandMapping mapping{scfg.uses_path, scfg.uses_joints, cfg.robot_max_speed,
                                        cfg.path_scale, session::kJointCount};
  std::map<std::string, std::pair<SteadyClock::time_point, msg::HealthState>> services;
  std::string watchdog_reason;
  // The process (host, pid) each service's heartbeats came from, and the services seen restarted
  // since the watchdog last looked: a restart within the heartbeat timeout is no silence, but the
  // restarted process lost its state mid-repetition (filters, windows, the device link), so it is
  // a fault like a loss.
  std::map<std::string, std::pair<std::string, long long>> service_process;
  std::map<std::string, std::string> restarted;

  auto robot_writer = participant.make_writer<msg::RobotCommand>(topics::kRobotCommand);
  auto stim_writer = participant.make_writer<msg::StimulationCommand>(topics::kStimCommand);
  auto state_writer = participant.make_writer<msg::SessionState>(topics::kSessionState);
  auto event_writer = participant.make_writer<msg::SessionEvent>(topics::kSessionEvents);
  auto outcome_writer = participant.make_writer<msg::RepetitionOutcome>(topics::kRepetitionOutcome);
  auto safety_writer = participant.make_writer<msg::SafetyEvent>(topics::kSafetyEvents);
  auto rest_request_writer =
      participant.make_writer<msg::RestSegmentRequest>(topics::kRestSegmentRequest);
  auto calibration_writer =
      participant.make_writer<msg::SessionCalibration>(topics::kSessionCalibration);
  // The latched emergency stop as the coordinator holds it for the bed: a station's stop is
  // repeated here (it stays latched when the station's process has gone), and only this writer's
  // reset is accepted by the bridges, sent when a therapist asks (CMD_RELEASE_ESTOP).
  auto estop_writer = participant.make_writer<msg::EmergencyStop>(topics::kEmergencyStop);
  bool station_estop = false;  // a station's stop, repeated by estop_writer
  bool robot_estop_latched = false, stim_estop_latched = false;  // as the bridges report it

  // The checkpoint: continue this bed's session if the launcher restarted us (or --resume).
  const char* launch_env = std::getenv("REHAB_LAUNCH_ID");
  const std::string launch_id = launch_env ? launch_env : "";
  std::string checkpoint_file;
  if (!cfg.checkpoint_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(cfg.checkpoint_dir, ec);
    if (ec)
      throw std::runtime_error(file + ": checkpoint_dir " + cfg.checkpoint_dir + ": " +
                               ec.message());
    checkpoint_file =
        (std::filesystem::path(cfg.checkpoint_dir) / (participant.bed_id() + ".checkpoint.json"))
            .string();
    if (std::filesystem::exists(checkpoint_file)) {
      try {
        const auto j = config::load_json_file(checkpoint_file);
        const auto progress = progress_from(j, checkpoint_file);
        const std::string written_by =
            j.at("launch_id").is_string() ? j.at("launch_id").get<std::string>() : "";
        if (j.at("bed") != participant.bed_id()) {
          log->warn("checkpoint {} is of bed {}: ignored", checkpoint_file, j.at("bed").dump());
        } else if (!progress.in_progress) {
          log->info("checkpoint {}: no session in progress (completed {} of {})", checkpoint_file,
                    progress.completed, progress.repetitions_total);
        } else if (!args.get_flag("--resume") && (launch_id.empty() || written_by != launch_id)) {
          log->warn(
              "checkpoint {} of an earlier launch ({} of {} repetitions done) not continued; a new "
              "session "
              "starts (--resume continues it)",
              checkpoint_file, progress.completed, progress.repetitions_total);
        } else {
          const auto r = sess.restore(session_time(now_ns()), progress);
          if (r.accepted) {
            log->warn("continuing the session of checkpoint {}: {}", checkpoint_file, r.reason);
          } else {
            log->error("{}: {}", checkpoint_file, r.reason);
          }
        }
      } catch (const std::exception& e) {
        // Kept for inspection, never overwritten: nothing recorded is lost.
        const auto aside = checkpoint_file + ".bad-" + std::to_string(now_ns());
        std::error_code rename_ec;
        std::filesystem::rename(checkpoint_file, aside, rename_ec);
        log->error("unreadable checkpoint ({}); moved to {}; a new session starts", e.what(),
                   aside);
      }
    }
  }
  CheckpointWriter checkpoint_writer(checkpoint_file, log);
  std::optional<session::SessionProgress> checkpoint_written;
  std::uint64_t checkpoint_revision = 0;  // of the latest progress submitted
  // Called every period: the file is rewritten only when the progress changed. Returns the
  // revision the events of this period must wait for: what the audit trail and the outcomes say
  // (a repetition completed) is told only once a crash can no longer undo it.
  const auto checkpoint = [&] {
    if (checkpoint_file.empty()) return checkpoint_revision;
    auto p = sess.progress();
    if (checkpoint_written && same_progress(*checkpoint_written, p)) return checkpoint_revision;
    checkpoint_revision = checkpoint_writer.submit(
        checkpoint_json(p, participant.bed_id(), launch_id, cfg.session_file).dump(1) + "\n");
    checkpoint_written = std::move(p);
    return checkpoint_revision;
  };
  std::deque<std::pair<std::uint64_t, msg::SessionEvent>> events_held;
  std::deque<std::pair<std::uint64_t, msg::RepetitionOutcome>> outcomes_held;

  const auto coordinator_started = SteadyClock::now();
  const auto startup_grace = std::chrono::duration<double>(std::max(cfg.service_timeout_s, 3.0));
  const auto steady_s = [](SteadyClock::time_point t) {
    return std::chrono::duration<double>(t.time_since_epoch()).count();
  };
  // The decision inputs, each bounded on its own (faster than the heartbeat watchdog): the EMG
  // features behind every EMG trigger (aan, hybrid), the pain estimates behind pain supervision.
  std::vector<session::InputWatch::Stream> watched;
  constexpr std::size_t kNotWatched = ~std::size_t{0};
  std::size_t watch_features = kNotWatched, watch_pain = kNotWatched;
  if (scfg.protocol != session::Protocol::kOscs) {
    watch_features = watched.size();
    watched.push_back({topics::kEmgFeatures.name, cfg.input_timeout_s});
  }
  if (scfg.uses_pain) {
    watch_pain = watched.size();
    watched.push_back({topics::kPainEstimate.name, cfg.input_timeout_s});
  }
  session::InputWatch input_watch(watched);
  // A stream never heard counts as silent from then on (a coordinator restarted into a session).
  const double inputs_not_before_s = steady_s(
      coordinator_started + std::chrono::duration_cast<SteadyClock::duration>(startup_grace));
  // Required services not (or no longer) reporting healthy; with the mutex held.
  const auto services_not_ready = [&] {
    std::string missing;
    for (const auto& name : cfg.required_services) {
      auto it = services.find(name);
      if (it == services.end() ||
          SteadyClock::now() - it->second.first >
              std::chrono::duration<double>(cfg.service_timeout_s) ||
          it->second.second == msg::HEALTH_FAULT || it->second.second == msg::HEALTH_STOPPING) {
        missing += (missing.empty() ? "" : ", ") + name;
      }
    }
    if (const auto stale = input_watch.stale(steady_s(SteadyClock::now()))) {
      missing += (missing.empty() ? "" : ", ") + input_watch.describe(*stale);
    }
    return missing;
  };

  msg::RobotCommand rc;
  msg::StimulationCommand sc;
  // With the mutex held: runs the protocol at session time t and commands both bridges at once.
  // Called by the 50 Hz refresh and by every input that can change a decision (pain estimate, EMG
  // trigger, E-stop), so a decision never waits for the next refresh. cause_ns: the source
  // timestamp of that input (0 for the refresh), carried in the stimulation command so its latency
  // can be measured from any recording.
  const auto decide_and_command = [&](double t, std::int64_t cause_ns) {
    inputs.t_s = t;
    sess.update(inputs);
    const auto& out = sess.outputs();
    const bool arm = arm_window.arm(t);
    rc.source_timestamp_ns(0);
    session::fill_robot_command(out, mapping, inputs.joint_angle_rad, arm, rc);
    sc.source_timestamp_ns(0);
    session::fill_stim_command(out, arm, sc);
    sc.cause_timestamp_ns(cause_ns);
    // The stimulation command first: it is what an EMG-driven decision changes.
    stim_writer->write(sc);
    robot_writer->write(rc);
  };

  // A joint state with a non-finite value is never passed on (the session refuses a whole update
  // with one, latches included); it is a fault of the robot for the watchdog instead.
  auto bad_joint_state_until = SteadyClock::time_point{};
  auto joint_reader = participant.make_reader<msg::JointState>(
      topics::kJointState, {[&](const msg::JointState& js, const auto&) {
        bool finite = std::isfinite(js.end_effector_position_m()) &&
                      std::isfinite(js.end_effector_velocity_m_s());
        for (const auto& j : js.joints()) finite = finite && std::isfinite(j.position());
        if (!finite) {
          std::lock_guard<std::mutex> lock(mutex);
          bad_joint_state_until = SteadyClock::now() + std::chrono::milliseconds(500);
          return;
        }
        if (!js.end_effector_sample()) return;
        std::lock_guard<std::mutex> lock(mutex);
        inputs.position_m = js.end_effector_position_m();
        inputs.velocity_m_s = js.end_effector_velocity_m_s();
        for (std::size_t i = 0; i < js.joints().size() && i < session::kJointCount; ++i) {
          inputs.joint_angle_rad[i] = js.joints()[i].position();
        }
      }});
  auto status_reader = participant.make_reader<msg::RobotStatus>(
      topics::kRobotStatus, {[&](const msg::RobotStatus& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        inputs.robot_at_start = s.at_start();
        inputs.robot_holding = s.mode() == msg::ROBOT_HOLD || s.mode() == msg::ROBOT_SAFE;
        robot_armed = s.armed();
        robot_estop_latched = s.estop_latched();
        inputs.external_estop = station_estop || robot_estop_latched || stim_estop_latched;
      }});
  auto stim_status_reader = participant.make_reader<msg::StimulatorStatus>(
      topics::kStimStatus, {[&](const msg::StimulatorStatus& s, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        stim_armed = s.armed();
        stim_estop_latched = s.estop_latched();
        inputs.external_estop = station_estop || robot_estop_latched || stim_estop_latched;
      }});
  auto pain_reader = participant.make_reader<msg::PainEstimate>(
      topics::kPainEstimate, {[&](const msg::PainEstimate& p, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!std::isfinite(p.pain())) return;
        if (watch_pain != kNotWatched) input_watch.seen(watch_pain, steady_s(SteadyClock::now()));
        inputs.pain.present = true;
        inputs.pain.level = p.pain();
        inputs.pain.t_s = session_time(p.source_timestamp_ns());
        decide_and_command(session_time(now_ns()), p.source_timestamp_ns());
      }});
  // Only their arrival is used: the EMG path is alive (the triggers themselves are sporadic).
  std::unique_ptr<dds::Reader<msg::EmgFeatures>> features_reader;
  if (watch_features != kNotWatched) {
    features_reader = participant.make_reader<msg::EmgFeatures>(
        topics::kEmgFeatures, {[&](const msg::EmgFeatures&, const auto&) {
          std::lock_guard<std::mutex> lock(mutex);
          input_watch.seen(watch_features, steady_s(SteadyClock::now()));
        }});
  }
  auto trigger_reader = participant.make_reader<msg::EmgTrigger>(
      topics::kEmgTriggers, {[&](const msg::EmgTrigger& t, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        const auto verdict = sess.emg_trigger(session_time(t.source_timestamp_ns()));
        decide_and_command(session_time(now_ns()), t.source_timestamp_ns());
        log->info("EMG trigger at {:.2f} s: {}", session_time(t.source_timestamp_ns()),
                  session::to_string(verdict));
      }});
  auto rest_result_reader = participant.make_reader<msg::EmgRestCalibration>(
      topics::kEmgRestCalibration, {[&](const msg::EmgRestCalibration& r, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        const bool taken = sess.rest_calibration_result(from_msg(r));
        log->info(
            "EMG rest result {} ({}): threshold {:.2f} uV = mean {:.2f} + {} x SD {:.2f} over "
            "{:.3f} s, {} "
            "samples{}{}",
            r.request_id(), taken ? "taken" : "ignored", r.threshold_uv(), r.mean_uv(), r.k_sd(),
            r.sd_uv(), r.duration_s(), r.samples(), r.valid() ? "" : "; invalid: ", r.reason());
      }});
  auto estop_reader = participant.make_reader<msg::EmergencyStop>(
      topics::kEmergencyStop, {[&](const msg::EmergencyStop& e, const dds::fdds::SampleInfo& info) {
        // Our own samples come back in-process: the stop is ours already.
        if (dds::guid_of(info.publication_handle).guidPrefix == participant.guid_prefix()) return;
        std::lock_guard<std::mutex> lock(mutex);
        const auto who =
            participant.announced_identity(dds::guid_of(info.publication_handle).guidPrefix);
        if (!e.engaged()) {
          // The bridges take a reset from this coordinator only; a station asks with
          // CMD_RELEASE_ESTOP.
          log->warn(
              "emergency-stop reset written by {} ({}) ignored: a release is CMD_RELEASE_ESTOP to "
              "the coordinator",
              e.issuer(), who.empty() ? "unknown identity" : who);
          return;
        }
        const bool first = !station_estop;
        station_estop = true;
        inputs.external_estop = true;
        decide_and_command(session_time(now_ns()), e.source_timestamp_ns());
        log->warn("emergency stop ENGAGED by {} ({}): {}", e.issuer(),
                  who.empty() ? "unknown identity" : who, e.reason());
        if (first) {
          msg::EmergencyStop latch;
          latch.engaged(true);
          latch.issuer("aan_coordinator, latched for " + e.issuer());
          latch.reason(e.reason());
          estop_writer->write(latch);
        }
      }});
  auto heartbeat_reader = participant.make_reader<msg::Heartbeat>(
      topics::kHeartbeat, {[&](const msg::Heartbeat& h, const auto&) {
        std::lock_guard<std::mutex> lock(mutex);
        services[h.service()] = {SteadyClock::now(), h.state()};
        const std::pair<std::string, long long> process{h.host(), static_cast<long long>(h.pid())};
        auto [it, first] = service_process.emplace(h.service(), process);
        if (!first && it->second != process) {
          restarted[h.service()] = h.service() + " restarted (pid " +
                                   std::to_string(it->second.second) + " -> " +
                                   std::to_string(process.second) + " on " + process.first + ")";
          it->second = process;
        }
      }});
  // With the mutex held: an answer of the audit trail to a command the node itself decides.
  const auto answer = [&](double t, const msg::SessionControl& c, const dds::fdds::SampleInfo& info,
                          bool accepted, const std::string& text) {
    msg::SessionEvent ev;
    ev.kind(msg::EVENT_COMMAND);
    ev.session_time_s(t);
    ev.repetition(static_cast<std::uint32_t>(sess.outputs().repetition));
    ev.from_state(msg::AAN_NONE);
    ev.to_state(msg::AAN_NONE);
    ev.text(text);
    ev.verdict(accepted ? msg::VERDICT_ACCEPTED : msg::VERDICT_REFUSED);
    ev.command(c.command());
    ev.command_sequence(c.sequence_number());
    ev.command_participant(dds::to_hex(dds::guid_of(info.publication_handle).guidPrefix));
    event_writer->write(ev);
  };
  auto control_reader = participant.make_reader<msg::SessionControl>(
      topics::kSessionControl,
      {[&](const msg::SessionControl& c, const dds::fdds::SampleInfo& info) {
        std::lock_guard<std::mutex> lock(mutex);
        // The audit trail names the station's identity as well as what it says it is.
        const auto identity =
            participant.announced_identity(dds::guid_of(info.publication_handle).guidPrefix);
        const std::string by =
            c.issuer() + (identity.empty() ? std::string() : " [" + identity + "]");
        if (c.command() == msg::CMD_RELEASE_ESTOP) {
          const double t = session_time(now_ns());
          if (!inputs.external_estop) {
            answer(t, c, info, false,
                   "command_rejected: therapist release_emergency_stop rejected: no emergency stop "
                   "is engaged");
            return;
          }
          msg::EmergencyStop release;
          release.engaged(false);
          release.issuer("aan_coordinator, for " + by);
          release.reason("released by the therapist");
          estop_writer->write(release);
          station_estop = false;
          log->warn("emergency stop released for {}", by);
          answer(t, c, info, true,
                 "command: therapist release_emergency_stop: released by " + by +
                     "; the bridges stay disarmed until armed (reset the session's latch, then "
                     "resume)");
          return;
        }
        auto cmd = to_command(c);
        if (cmd) {
          cmd->sequence = c.sequence_number();
          cmd->origin = dds::to_hex(dds::guid_of(info.publication_handle).guidPrefix);
        }
        if (!cmd) {
          log->warn("unknown control command {} from {}", static_cast<int>(c.command()),
                    c.issuer());
          return;
        }
        const double t = session_time(now_ns());
        // What would move the patient needs every required service reporting healthy first.
        if (cmd->kind == session::CommandKind::kStart ||
            cmd->kind == session::CommandKind::kResume ||
            cmd->kind == session::CommandKind::kCalibrate) {
          if (const auto missing = services_not_ready(); !missing.empty()) {
            const std::string why = std::string("therapist ") + session::to_string(cmd->kind) +
                                    " rejected: not ready: " + missing;
            log->warn("command from {}: {}", c.issuer(), why);
            answer(t, c, info, false, "command_rejected: " + why);
            return;
          }
        }
        const auto result = sess.command(t, *cmd);
        log->info(
            "command {} from {}: {}{}", session::to_string(cmd->kind), by,
            result.accepted ? "accepted" : "rejected: ", result.accepted ? "" : result.reason);
        // An explicit therapist action (start, resume, calibrate) arms the bridges.
        if (result.accepted) arm_window.on_accepted(cmd->kind, t);
      }});

  msg::SessionState st;
  st.protocol(scfg.protocol == session::Protocol::kAan    ? msg::PROTOCOL_AAN
              : scfg.protocol == session::Protocol::kOscs ? msg::PROTOCOL_OSCS
                                                          : msg::PROTOCOL_HYBRID);
  std::size_t outcomes_published = 0;
  std::uint32_t segment_published = 0;
  std::uint64_t calibration_revision_published = 0;
  auto published_phase = sess.outputs().phase;
  node::PeriodicLoop loop(topics::kCommandRefreshPeriod);
  bool recording_fault_paused = false;  // this episode of a recorder FAULT has paused the session
  auto next_state = SteadyClock::now();
  auto next_heartbeat = SteadyClock::now();
  health.set_state(msg::HEALTH_OK);
  log->info("running: protocol {}, {} repetitions, session file {}",
            session::to_string(scfg.protocol), scfg.repetitions, cfg.session_file);
  while (!node::shutdown_requested()) {
    loop.wait();
    // Our own heartbeat is delivered in-process on this thread, and its reader takes the mutex:
    // publish it after the locked part.
    const bool heartbeat_due = SteadyClock::now() >= next_heartbeat;
    if (heartbeat_due) {
      next_heartbeat = SteadyClock::now() + topics::kHeartbeatPeriod;
      // A checkpoint that cannot be written (a full disk) silently ended crash recovery: say so.
      if (const auto why = checkpoint_writer.problem(); !why.empty()) {
        health.set_state(msg::HEALTH_DEGRADED, "crash recovery off: the checkpoint " +
                                                   checkpoint_file + " cannot be written: " + why);
      } else {
        health.set_state(msg::HEALTH_OK);
      }
      health.publish(loop.count(), loop.take_max_period_ms(), loop.overruns(),
                     joint_reader->sequence_gaps() + trigger_reader->sequence_gaps());
    }
    std::lock_guard<std::mutex> lock(mutex);
    const double t = session_time(now_ns());
    // System watchdog: every required service must keep reporting, healthy, while a session runs.
    const auto phase_before = sess.outputs().phase;
    const bool session_active =
        phase_before == session::Phase::kRunning || phase_before == session::Phase::kReturning ||
        phase_before == session::Phase::kPaused || phase_before == session::Phase::kCalibrating ||
        phase_before == session::Phase::kCalibrationFailed;
    // What stops the session, with its kind as a typed field (never read back from the text).
    struct Loss {
      msg::SafetyEventKind kind = msg::SAFETY_SERVICE_LOST;
      std::string subject;  // the service or the topic
      std::string reason;
    } loss;
    const auto lose = [&](msg::SafetyEventKind kind, std::string subject, std::string reason) {
      if (loss.reason.empty()) loss = {kind, std::move(subject), std::move(reason)};
    };
    if (session_active) {
      // A decision input silent for longer than its bound: stimulation stops now, before any
      // heartbeat watchdog would notice the service behind it.
      if (const auto silent = input_watch.lost(steady_s(SteadyClock::now()), inputs_not_before_s)) {
        const auto& stream = input_watch.streams()[silent->stream];
        lose(msg::SAFETY_DEADLINE_MISSED, stream.name,
             "input lost: " + input_watch.describe(*silent));
      }
      for (const auto& name : cfg.required_services) {
        if (!loss.reason.empty()) break;
        auto it = services.find(name);
        // Not heard yet: lost only once the startup grace has passed (a coordinator restarted into
        // a session in progress first has to discover everyone; meanwhile the session is paused,
        // and resume is refused until every required service reports).
        const bool heard = it != services.end();
        const auto silence = SteadyClock::now() - (heard ? it->second.first : coordinator_started);
        if (silence >
            (heard ? std::chrono::duration<double>(cfg.service_timeout_s) : startup_grace)) {
          lose(msg::SAFETY_SERVICE_LOST, name,
               name + " lost (no heartbeat for " +
                   std::to_string(static_cast<int>(cfg.service_timeout_s * 1000)) + " ms)");
        } else if (it != services.end() && it->second.second == msg::HEALTH_FAULT) {
          lose(msg::SAFETY_SERVICE_FAULT, name, name + " reports a fault");
        } else if (it != services.end() && it->second.second == msg::HEALTH_STOPPING) {
          lose(msg::SAFETY_SERVICE_LOST, name, name + " is stopping");
        } else if (auto r = restarted.find(name); r != restarted.end()) {
          lose(msg::SAFETY_SERVICE_LOST, name, r->second);
        }
      }
      if (SteadyClock::now() < bad_joint_state_until) {
        lose(msg::SAFETY_SERVICE_FAULT, "robot_bridge",
             "robot_bridge joint state not finite (fault)");
      }
      // A bridge that disarmed on its own (it lost our commands) must be re-armed explicitly.
      if (was_armed_once && !robot_armed && t > arm_window.until_s() + 0.2) {
        lose(msg::SAFETY_SERVICE_FAULT, "robot_bridge", "robot bridge disarmed itself");
      }
      // So must a stimulator that switched off on its own (e.g. a device fault): FES would be
      // believed on while there is none.
      if (stim_was_armed_once && !stim_armed && t > arm_window.until_s() + 0.2) {
        lose(msg::SAFETY_SERVICE_FAULT, "stimulator_bridge", "stimulator bridge disarmed itself");
      }
    }
    const std::string& lost = loss.reason;
    // A restart is reported once (the session's fault latches it until reset); one outside a
    // session (or after the fault was raised) changes nothing.
    if (!session_active || !lost.empty()) restarted.clear();
    if (robot_armed) was_armed_once = true;
    if (stim_armed) stim_was_armed_once = true;
    if (!session_active) was_armed_once = stim_was_armed_once = false;
    inputs.watchdog_fault = !lost.empty();
    // One event per loss (an input's silence grows every period; the kind and subject do not).
    const std::string loss_key =
        lost.empty() ? "" : loss.subject + "#" + std::to_string(static_cast<int>(loss.kind));
    if (!lost.empty() && loss_key != watchdog_reason) {
      log->error("watchdog: {} — safety stop", lost);
      msg::SafetyEvent ev;
      ev.kind(loss.kind);
      ev.source("aan_coordinator");
      ev.subject(loss.subject);
      ev.reason(lost);
      safety_writer->write(ev);
    }
    watchdog_reason = loss_key;
    // A recording that cannot be written (the recorder's heartbeat says FAULT: a full disk, an I/O
    // error) pauses a running session, once per episode: the therapist sees why and decides; a
    // resume goes on unrecorded until the recorder can write again. (The recorder is not a
    // required service: losing its process does not stop therapy, a restart continues the file.)
    {
      const auto rec = services.find("session_recorder");
      const bool recorder_fault = rec != services.end() &&
                                  rec->second.second == msg::HEALTH_FAULT &&
                                  SteadyClock::now() - rec->second.first <
                                      std::chrono::duration<double>(cfg.service_timeout_s);
      if (recorder_fault && !recording_fault_paused && lost.empty() &&
          (phase_before == session::Phase::kRunning ||
           phase_before == session::Phase::kReturning)) {
        auto pause =
            session::Command::make(session::CommandKind::kPause, 0.0, session::StimMode::kOff);
        pause.origin = "aan_coordinator";
        const auto r = sess.command(t, pause);
        log->error("the recording cannot be written: session {}",
                   r.accepted ? "paused" : "not paused: " + r.reason);
        msg::SafetyEvent ev;
        ev.kind(msg::SAFETY_SERVICE_FAULT);
        ev.source("aan_coordinator");
        ev.subject("session_recorder");
        ev.reason("the recording cannot be written: session paused until the therapist resumes");
        safety_writer->write(ev);
        recording_fault_paused = true;
      }
      if (!recorder_fault) recording_fault_paused = false;
    }
    // Commands, refreshed every period so the bridges' deadlines hold while we are alive.
    decide_and_command(t, 0);
    const auto& out = sess.outputs();
    const std::uint64_t durable_after = checkpoint();

    for (const auto& e : sess.events()) {
      msg::SessionEvent ev;
      ev.kind(to_msg(e.kind));
      // A pause and its end are events of their own kind (the phases are typed on the event).
      if (e.to_phase == session::Phase::kPaused) ev.kind(msg::EVENT_PAUSED);
      if (e.from_phase == session::Phase::kPaused &&
          (e.to_phase == session::Phase::kRunning || e.to_phase == session::Phase::kReturning ||
           e.to_phase == session::Phase::kCalibrating)) {
        ev.kind(msg::EVENT_RESUMED);
      }
      ev.session_time_s(e.t_s);
      ev.repetition(static_cast<std::uint32_t>(e.repetition));
      ev.from_state(msg::AAN_NONE);
      ev.to_state(msg::AAN_NONE);
      if (e.kind == session::EventKind::kStateTransition) {
        if (auto f = session::parse_aan_state(e.from)) ev.from_state(to_msg(*f));
        if (auto to = session::parse_aan_state(e.to)) ev.to_state(to_msg(*to));
      }
      ev.text(std::string(session::to_string(e.kind)) + ": " + e.reason);
      ev.verdict(!e.command           ? msg::VERDICT_NONE
                 : e.command_accepted ? msg::VERDICT_ACCEPTED
                                      : msg::VERDICT_REFUSED);
      ev.command(e.command ? to_msg(*e.command) : msg::CMD_START);
      ev.command_sequence(e.command_sequence);
      ev.command_participant(e.command_origin);
      events_held.emplace_back(durable_after, ev);
      log->info("t={:.2f} rep {} {}: {}", e.t_s, e.repetition, session::to_string(e.kind),
                e.reason);
    }
    // Calibration: the announced rest segment, and the record whenever it changes.
    const auto& cal = sess.calibration();
    if (cal.segment().request_id != segment_published) {
      segment_published = cal.segment().request_id;
      const auto to_ns = [&](double t_s) {
        return epoch_ns + static_cast<std::int64_t>(std::llround(t_s * 1e9));
      };
      msg::RestSegmentRequest req;
      req.request_id(segment_published);
      req.segment_start_ns(to_ns(cal.segment().start_t_s));
      req.segment_end_ns(to_ns(cal.segment().end_t_s));
      req.k_sd(cal.segment().k_sd);
      rest_request_writer->write(req);
    }
    if (cal.record().revision != calibration_revision_published) {
      calibration_revision_published = cal.record().revision;
      auto rec = to_msg(cal.record(), scfg);
      calibration_writer->write(rec);
    }
    const std::string last_reason =
        sess.events().empty() ? st.reason() : sess.events().back().reason;
    sess.clear_events();
    const auto& outcomes = sess.outcomes();
    for (; outcomes_published < outcomes.size(); ++outcomes_published) {
      const auto& o = outcomes[outcomes_published];
      msg::RepetitionOutcome m;
      m.repetition(static_cast<std::uint32_t>(o.repetition));
      m.target_state(o.target_state ? to_msg(*o.target_state) : msg::AAN_NONE);
      m.final_state(to_msg(o.final_state));
      const auto rel = [&](double abs_t) {
        return std::isfinite(abs_t) ? abs_t - o.start_t_s : -1.0;
      };
      // The EMG trigger that counts: the decisive one, else the first before FES began (later
      // ones are stimulation artefacts or effort while already supported).
      double trigger_t = o.decisive_trigger_t_s;
      for (int i = 0; !std::isfinite(trigger_t) && i < std::min<int>(o.trigger_count, 8); ++i) {
        if (!std::isfinite(o.fes_onset_t_s) ||
            o.trigger_t_s[static_cast<std::size_t>(i)] < o.fes_onset_t_s) {
          trigger_t = o.trigger_t_s[static_cast<std::size_t>(i)];
        }
      }
      m.trigger_time_s(rel(trigger_t));
      m.fes_onset_s(rel(o.fes_onset_t_s));
      m.mech_onset_s(rel(o.mech_onset_t_s));
      m.completion_time_s(or_minus_one(o.completion_s));
      m.range_of_motion_m(o.rom_m);
      m.peak_pain(or_minus_one(o.peak_pain));
      outcomes_held.emplace_back(durable_after, m);
    }
    // Published once the checkpoint of their period is written (at once without a checkpoint); a
    // repetition's outcome before the events that announce its end.
    const std::uint64_t durable = checkpoint_writer.done();
    while (!outcomes_held.empty() && outcomes_held.front().first <= durable) {
      outcome_writer->write(outcomes_held.front().second);
      outcomes_held.pop_front();
    }
    while (!events_held.empty() && events_held.front().first <= durable) {
      event_writer->write(events_held.front().second);
      events_held.pop_front();
    }
    // A phase change (also one decided in an input callback since the last period) is published
    // now.
    if (SteadyClock::now() >= next_state || out.phase != published_phase) {
      published_phase = out.phase;
      next_state = SteadyClock::now() + topics::kSessionStatePeriod;
      st.source_timestamp_ns(0);
      st.phase(to_msg(out.phase));
      const bool calibrating = out.phase == session::Phase::kCalibrating ||
                               out.phase == session::Phase::kCalibrationFailed;
      st.aan_state(out.repetition > 0 && !calibrating ? to_msg(out.aan_state) : msg::AAN_NONE);
      st.repetition(static_cast<std::uint32_t>(out.repetition));
      st.repetitions_total(static_cast<std::uint32_t>(out.repetitions_total));
      st.repetitions_remaining(static_cast<std::uint32_t>(out.repetitions_remaining));
      st.session_time_s(t);
      st.pain(or_minus_one(out.pain_level));
      st.stim_mode(to_msg(out.stimulation.mode));
      st.robot_mode(to_msg(out.robot.mode));
      st.end_effector_position_m(inputs.position_m);
      st.end_effector_velocity_m_s(inputs.velocity_m_s);
      st.reason(last_reason);
      st.emg_threshold_scale(out.emg_threshold_scale);
      st.velocity_threshold_mm_s(out.velocity_threshold_m_s * 1000.0);
      st.wait_limit_s(out.wait_limit_s);
      st.pain_threshold(out.pain_threshold);
      st.estop_engaged(out.phase == session::Phase::kEstopped || inputs.external_estop);
      st.stim_activation(to_msg(sess.stim_activation()));
      st.manual_stim_mode(to_msg(sess.manual_stim_mode()));
      state_writer->write(st);
    }
  }
  // What the audit trail still holds back is told now (the last checkpoint is being written).
  for (auto& [r, m] : outcomes_held) outcome_writer->write(m);
  for (auto& [r, ev] : events_held) event_writer->write(ev);
  // Explicit safe commands before leaving (the bridges would also stop on their own).
  rc.mode(msg::ROBOT_HOLD);
  rc.arm(false);
  sc.mode(msg::STIM_OFF);
  sc.channels().clear();
  sc.arm(false);
  for (int i = 0; i < 3; ++i) {
    rc.source_timestamp_ns(0);
    sc.source_timestamp_ns(0);
    robot_writer->write(rc);
    stim_writer->write(sc);
  }
  log->info("stopped: robot hold and stimulation off commanded");
  return 0;  // the checkpoint writer finishes its last write as it is destroyed
}

}  // namespace
}  // namespace rehab

int main(int argc, char** argv) {
  return rehab::cli::guarded_main("aan_coordinator", [&] { return rehab::run(argc, argv); });
}
