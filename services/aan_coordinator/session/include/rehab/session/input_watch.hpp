// The input streams a session's stimulation decision depends on (EMG features for the EMG trigger,
// pain estimates for pain supervision), each with its own bound on silence. A stream silent for
// longer than its bound while a session runs is lost: the coordinator stops stimulation at once,
// without waiting for the heartbeat watchdog (the second line). A stream never heard counts as
// silent since `not_before` (the coordinator's start, for one restarted into a running session),
// so a reader that never matched its writer is lost too. A session does not start unless every
// watched stream is fresh. Pure logic in the coordinator's steady time (seconds).
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace rehab::session {

class InputWatch {
 public:
  struct Stream {
    std::string name;  // what the stream is, for messages: e.g. "rehab/pain/estimate"
    double timeout_s;  // longest silence allowed while a session runs
  };
  struct Silence {
    std::size_t stream;  // index into streams()
    double silent_s;     // how long it has been silent (or since not_before, if never heard)
    bool never_heard;
  };

  InputWatch() = default;
  // Throws std::invalid_argument on an empty name or a bound that is not positive and finite.
  explicit InputWatch(std::vector<Stream> streams);

  void seen(std::size_t stream, double now_s);
  // The first stream silent for longer than its bound, if any.
  std::optional<Silence> lost(double now_s, double not_before_s) const;
  // Every stream with a sample within its bound (what a session needs to start); the first that
  // has none otherwise.
  std::optional<Silence> stale(double now_s) const;
  // "rehab/pain/estimate: no sample for 0.123 s (bound 0.060 s)", or "... never received".
  std::string describe(const Silence& s) const;

  const std::vector<Stream>& streams() const { return streams_; }

 private:
  std::vector<Stream> streams_;
  std::vector<std::optional<double>> last_;
};

}  // namespace rehab::session
