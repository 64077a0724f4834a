// Benchmark (not a ctest test): records a session's traffic in real time through RecordingQueue
// and prints drops, the recorder's CPU share and bytes per second, per compression, with
// uncompressed recording as the baseline measured in the same run. Then the peak rate unpaced.
//
// usage: mcap_bench_recording [--seconds S] [--dir DIR]
// Traffic: 8 EMG channels at 10 kHz in frames of 10 samples per channel (1 kHz frames), EMG
// features and pain at 20 Hz, joint state and session state at 50 Hz, triggers at 1 Hz.
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <sys/resource.h>
#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "rehab/mcap/recording_queue.hpp"
#include "test_messages.hpp"

using namespace rehab::mcap;

namespace {

constexpr const char* kIdl = R"(
module rehab { module msg {
  struct EmgFrame { uint64 stamp_ns; uint32 sequence; uint16 channel_count; uint16 samples_per_channel;
                    sequence<float> samples_uv; };
  struct Features { uint64 stamp_ns; float rms[8]; float ssi[8]; float v_order[8]; float log_detector[8]; };
  struct JointState { uint64 stamp_ns; double angle_rad[2]; double torque_nm[2]; double end_effector_velocity_m_s; };
  struct SessionState { uint64 stamp_ns; uint32 repetition; int32 aan_state; double velocity_threshold_m_s; };
  struct PainEstimate { uint64 stamp_ns; double pain; };
  struct EmgTrigger { uint64 stamp_ns; uint32 channel; };
}; };
)";

double cpu_seconds(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

struct Stream {
  uint16_t channel;
  int period_us;
  std::vector<uint8_t> payload;
  bool noisy = false;  // EMG: fresh noise in every frame, as real EMG compresses
  uint32_t seq = 0;
  int64_t next_us = 0;
};

std::vector<uint8_t> cdr_bytes(size_t floats, size_t prefix_bytes) {
  std::vector<char> buf(64 + prefix_bytes + floats * 4);
  eprosima::fastcdr::FastBuffer fb(buf.data(), buf.size());
  eprosima::fastcdr::Cdr c(fb, eprosima::fastcdr::Cdr::LITTLE_ENDIANNESS,
                           eprosima::fastcdr::Cdr::DDS_CDR);
  c.serialize_encapsulation();
  c << uint64_t{1700000000000000000ull};
  for (size_t i = 0; i < prefix_bytes / 4; ++i) c << uint32_t(i);
  std::vector<float> v(floats);
  for (size_t i = 0; i < floats; ++i)
    v[i] = static_cast<float>(50.0 * std::sin(i * 0.37) + (i % 7));
  c << v;
  return std::vector<uint8_t>(buf.begin(),
                              buf.begin() + static_cast<long>(c.getSerializedDataLength()));
}

struct Result {
  double wall_s = 0, recorder_cpu_s = 0;
  uint64_t messages = 0, drops = 0, bytes = 0;
};

Result run(const std::string& path, Compression c, double seconds, bool paced) {
  WriterOptions wo;
  wo.compression = c;
  RecordingQueue q(path, wo, {});
  auto sch = [&](const char* t) { return q.add_schema(t, "omgidl", kIdl); };
  std::vector<Stream> streams;
  streams.push_back({q.add_channel("rehab/emg/frames", "cdr", sch("rehab::msg::EmgFrame")), 1000,
                     cdr_bytes(80, 8), true});
  streams.push_back({q.add_channel("rehab/emg/features", "cdr", sch("rehab::msg::Features")), 50000,
                     cdr_bytes(32, 0)});
  streams.push_back({q.add_channel("rehab/robot/joint_state", "cdr", sch("rehab::msg::JointState")),
                     20000, cdr_bytes(10, 0)});
  streams.push_back({q.add_channel("rehab/session/state", "cdr", sch("rehab::msg::SessionState")),
                     20000, cdr_bytes(4, 4)});
  streams.push_back({q.add_channel("rehab/pain/estimate", "cdr", sch("rehab::msg::PainEstimate")),
                     50000, cdr_bytes(2, 0)});
  streams.push_back({q.add_channel("rehab/emg/triggers", "cdr", sch("rehab::msg::EmgTrigger")),
                     1000000, cdr_bytes(0, 4)});
  const double proc0 = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID);
  const double self0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  const auto start = std::chrono::steady_clock::now();
  const int64_t end_us = static_cast<int64_t>(seconds * 1e6);
  Result r;
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 40.f);
  int64_t now_us = 0;
  while (now_us < end_us) {
    int64_t next = end_us;
    for (auto& s : streams) {
      while (s.next_us <= now_us) {
        const uint64_t t = 1700000000000000000ull + static_cast<uint64_t>(s.next_us) * 1000u;
        if (s.noisy) {
          // Samples (from byte 24, after header, stamp, two ids and the count): noise quantised
          // to 0.5 uV as an ADC would.
          const size_t n = (s.payload.size() - 24) / 4;
          for (size_t i = 0; i < n; ++i) {
            const float v = std::round(noise(rng) * 2.f) / 2.f;
            std::memcpy(s.payload.data() + 24 + i * 4, &v, 4);
          }
        }
        if (!q.try_push(s.channel, s.seq++, t, t, s.payload.data(), s.payload.size())) ++r.drops;
        ++r.messages;
        s.next_us += s.period_us;
      }
      next = std::min(next, s.next_us);
    }
    if (paced) {
      std::this_thread::sleep_until(start + std::chrono::microseconds(next));
      now_us = next;
    } else {
      now_us = next;  // as fast as the queue takes them
    }
  }
  q.stop();
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // The recorder's share: process CPU minus this (producer) thread's own.
  r.recorder_cpu_s = (cpu_seconds(CLOCK_PROCESS_CPUTIME_ID) - proc0) -
                     (cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - self0);
  r.bytes = q.stats().bytes_written;
  r.drops += q.stats().total_lost() - q.stats().dropped_queue_full;
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10;
  std::string dir;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: mcap_bench_recording [--seconds S] [--dir DIR]\n");
      return 0;
    } else if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (a == "--dir" && i + 1 < argc) {
      dir = argv[++i];
    } else {
      std::fprintf(stderr, "mcap_bench_recording: unknown option '%s'\n", a.c_str());
      return 2;
    }
  }
  if (dir.empty()) dir = test::make_temp_dir("bench");
  std::printf("real-time session traffic for %.1f s (8 x 10 kHz EMG + other topics), files in %s\n",
              seconds, dir.c_str());
  std::printf("%-6s %10s %8s %12s %12s %10s %9s\n", "codec", "messages", "drops", "recorder CPU",
              "MB/s on disk", "ratio", "CPU ratio");
  Result base;
  for (Compression c : {Compression::kNone, Compression::kZstd, Compression::kLz4}) {
    const char* name = c == Compression::kNone ? "none" : compression_name(c);
    const Result r = run(dir + "/paced_" + name + ".mcap", c, seconds, true);
    if (c == Compression::kNone) base = r;
    std::printf("%-6s %10llu %8llu %11.2f%% %12.3f %9.3fx %8.2fx\n", name,
                static_cast<unsigned long long>(r.messages),
                static_cast<unsigned long long>(r.drops), 100.0 * r.recorder_cpu_s / r.wall_s,
                r.bytes / r.wall_s / 1e6,
                static_cast<double>(r.bytes) / static_cast<double>(base.bytes),
                r.recorder_cpu_s / std::max(base.recorder_cpu_s, 1e-9));
  }
  const double unpaced_seconds = seconds * 30;
  std::printf("\nunpaced (peak rate of try_push + writer thread), %0.1f s of session traffic:\n",
              unpaced_seconds);
  std::printf("%-6s %14s %8s %12s\n", "codec", "messages/s", "drops", "x real time");
  for (Compression c : {Compression::kNone, Compression::kZstd, Compression::kLz4}) {
    const char* name = c == Compression::kNone ? "none" : compression_name(c);
    const Result r = run(dir + "/unpaced_" + name + ".mcap", c, unpaced_seconds, false);
    std::printf("%-6s %14.0f %8llu %11.1fx\n", name, r.messages / r.wall_s,
                static_cast<unsigned long long>(r.drops), unpaced_seconds / r.wall_s);
  }
  return 0;
}
