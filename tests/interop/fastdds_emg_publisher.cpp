// Publishes EMG frames the way the sensor gateway does (the system's participant, topic table and
// QoS; --insecure: no DDS Security, this host only), with content the Cyclone DDS subscriber of
// this folder can check: frame k (1-based) has sequence number k, 2 channels x 5 samples, sample j
// of it equal to k + j / 10. Waits for a reader to match first.
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

#include "emg.h"
#include "emgPubSubTypes.h"
#include "rehab/common/cli.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/topics.hpp"

int main(int argc, char** argv) {
  using namespace rehab;
  cli::ArgParser args(
      "fastdds_emg_publisher",
      "Publishes numbered EMG frames on rehab/emg/frames for an interoperability test.");
  args.option("--domain", "N", "DDS domain id", std::string("0"));
  args.option("--bed", "ID", "bed id (partition bed:<id>)", std::string("interop"));
  args.option("--count", "N", "frames to publish", std::string("1001"));
  args.option("--match-timeout-s", "S", "how long to wait for a reader", std::string("30"));
  return cli::guarded_main("fastdds_emg_publisher", [&] {
    if (!args.parse(argc, argv)) return 0;
    rehab::dds::ParticipantOptions o;
    o.domain_id = args.get_int("--domain", 0, 232);
    o.bed_id = args.get("--bed");
    cli::check_bed_id(o.bed_id);
    o.insecure = true;
    o.name = "interop-publisher@" + o.bed_id;
    rehab::dds::Participant participant(o);
    auto writer = participant.make_writer<msg::EmgFrame>(topics::kEmgFrames);
    const int count = args.get_int("--count", 1, 1000000);
    if (!writer->wait_for_matched(
            1, std::chrono::seconds(args.get_int("--match-timeout-s", 1, 600)))) {
      std::fprintf(stderr, "fastdds_emg_publisher: no reader matched\n");
      return 1;
    }
    // Let the reader's side finish matching us too before the first sample.
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    msg::EmgFrame f;
    f.bed_id(o.bed_id);
    f.sample_rate_hz(1000.0);
    f.channel_count(2);
    f.samples_per_channel(5);
    auto next = std::chrono::steady_clock::now();
    for (int k = 1; k <= count; ++k) {
      f.sequence_number(static_cast<std::uint64_t>(k));
      f.first_sample_index(static_cast<std::uint64_t>(k - 1) * 5);
      f.source_timestamp_ns(static_cast<std::int64_t>(k) * 5'000'000);
      f.samples_uv().resize(10);
      for (int j = 0; j < 10; ++j)
        f.samples_uv()[static_cast<std::size_t>(j)] = static_cast<float>(k) + j / 10.0f;
      f.clipped_samples(0);
      writer->write(f);
      next += std::chrono::milliseconds(5);  // the gateway's rate: 5 samples at 1 kHz per frame
      std::this_thread::sleep_until(next);
    }
    // Reliable: give the last samples time to be acknowledged before the writer goes.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    std::printf("published %d frames\n", count);
    return 0;
  });
}
