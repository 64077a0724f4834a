// How many keys (instances) a reader holds. Heartbeats are keyed by bed and service, so a station
// that watches every bed holds beds x services instances; Fast DDS's default reader limit is 10
// instances, beyond which every sample of a new key is rejected: a monitor watching two beds heard
// only 5 of each bed's 8 services. These tests write heartbeats of many services over real DDS
// participants (UDP on this host, a domain and beds of their own) and count the keys that arrive.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "rehab/common/dds.hpp"
#include "rehab/common/topics.hpp"
#include "rehab/common/types.hpp"

namespace {
namespace dds = rehab::dds;
namespace msg = rehab::msg;
namespace topics = rehab::topics;

constexpr int kBeds = 3;
constexpr int kServicesPerBed = 12;  // more than Fast DDS's default of 10 instances, in one bed

dds::ParticipantOptions options(const std::string& bed) {
  dds::ParticipantOptions o;
  o.domain_id = 100 + static_cast<int>(getpid() % 100);
  o.bed_id = bed;
  o.no_shared_memory = true;
  o.insecure = true;  // QoS mechanics on this host only
  o.name = "test_dds_instances";
  return o;
}

std::string bed_name(int b) { return "inst" + std::to_string(getpid()) + "_" + std::to_string(b); }

struct Keys {
  std::mutex m;
  std::set<std::string> seen;  // "bed/service", of this test's beds only
  std::size_t size() {
    std::lock_guard<std::mutex> lock(m);
    return seen.size();
  }
};

TEST(DdsInstances, ReadersHoldEveryServiceOfEveryBed) {
  dds::Participant station(options(bed_name(0)));
  dds::Participant bed1_reader(options(bed_name(1)));
  Keys all, one;
  const auto prefix = "inst" + std::to_string(getpid()) + "_";
  auto every_bed = station.make_reader<msg::Heartbeat>(
      topics::kHeartbeat, {[&](const msg::Heartbeat& h, const auto&) {
        if (h.bed_id().rfind(prefix, 0) != 0) return;  // another test's bed on this domain
        std::lock_guard<std::mutex> lock(all.m);
        all.seen.insert(h.bed_id() + "/" + h.service());
      }},
      true);
  auto own_bed = bed1_reader.make_reader<msg::Heartbeat>(
      topics::kHeartbeat, {[&](const msg::Heartbeat& h, const auto&) {
        std::lock_guard<std::mutex> lock(one.m);
        one.seen.insert(h.bed_id() + "/" + h.service());
      }});
  // The recorder's archive reader too: one bed's keys.
  Keys archived;
  auto archive = bed1_reader.make_reader<msg::Heartbeat>(
      topics::kHeartbeat, {[&](const msg::Heartbeat& h, const auto&) {
        std::lock_guard<std::mutex> lock(archived.m);
        archived.seen.insert(h.bed_id() + "/" + h.service());
      }},
      false, true);

  std::vector<std::unique_ptr<dds::Participant>> beds;
  std::vector<std::unique_ptr<dds::Writer<msg::Heartbeat>>> writers;
  for (int b = 1; b <= kBeds; ++b) {
    beds.push_back(std::make_unique<dds::Participant>(options(bed_name(b))));
    for (int s = 0; s < kServicesPerBed; ++s) {
      writers.push_back(beds.back()->make_writer<msg::Heartbeat>(topics::kHeartbeat));
    }
  }
  const std::size_t want_all = kBeds * kServicesPerBed;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until &&
         (all.size() < want_all || one.size() < kServicesPerBed ||
          archived.size() < kServicesPerBed)) {
    for (std::size_t i = 0; i < writers.size(); ++i) {
      msg::Heartbeat h;
      h.service("service_" + std::to_string(i % kServicesPerBed));
      h.state(msg::HEALTH_OK);
      writers[i]->write(h);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(all.size(), want_all) << "keys of every bed held by a reader of every bed";
  EXPECT_EQ(one.size(), static_cast<std::size_t>(kServicesPerBed))
      << "keys of its bed held by a bed's reader";
  EXPECT_EQ(archived.size(), static_cast<std::size_t>(kServicesPerBed))
      << "keys held by an archive reader";
  EXPECT_EQ(every_bed->counters().rejected.load(), 0u);
  EXPECT_EQ(own_bed->counters().rejected.load(), 0u);
}

TEST(DdsInstances, KeysBeyondTheLimitAreCountedAsRefused) {
  // More services in one bed than a reader holds keys: the samples of the keys beyond are refused,
  // and counted, so a heartbeat reports them as lost instead of nothing showing at all.
  dds::Participant reader_side(options(bed_name(7)));
  Keys keys;
  auto reader = reader_side.make_reader<msg::Heartbeat>(topics::kHeartbeat,
                                                        {[&](const msg::Heartbeat& h, const auto&) {
                                                          std::lock_guard<std::mutex> lock(keys.m);
                                                          keys.seen.insert(h.service());
                                                        }});
  dds::Participant writer_side(options(bed_name(7)));
  std::vector<std::unique_ptr<dds::Writer<msg::Heartbeat>>> writers;
  const int services = dds::kMaxKeysPerBed + 8;
  for (int s = 0; s < services; ++s)
    writers.push_back(writer_side.make_writer<msg::Heartbeat>(topics::kHeartbeat));
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until &&
         (keys.size() < static_cast<std::size_t>(dds::kMaxKeysPerBed) ||
          reader->counters().rejected.load() == 0)) {
    for (int s = 0; s < services; ++s) {
      msg::Heartbeat h;
      h.service("service_" + std::to_string(s));
      writers[s]->write(h);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(keys.size(), static_cast<std::size_t>(dds::kMaxKeysPerBed));
  const auto refused = reader->counters().rejected.load();  // more may still arrive: repairs
  EXPECT_GT(refused, 0u);
  EXPECT_GE(reader_side.rejected_samples(), refused);
  reader.reset();  // a deleted reader's refusals stay in the participant's total
  EXPECT_GE(reader_side.rejected_samples(), refused);
}

TEST(DdsInstances, ALateReaderOfADeepWriterRefusesNothing) {
  // A writer of a volatile stream keeps kWriterRepairDepth samples; a reader matching it while it
  // writes learns of those (missing to it) before the writer's GAP says they are not for it. Fast
  // DDS refuses a sample while held + missing reach max_samples: a depth-1 status reader sized at
  // exactly keys x depth refused samples at every start.
  dds::Participant writer_side(options(bed_name(8)));
  auto writer = writer_side.make_writer<msg::StimulatorStatus>(topics::kStimStatus);
  std::atomic<bool> stop{false};
  std::thread pump([&] {
    msg::StimulatorStatus st;
    for (int i = 0; i < 20000 && !stop; ++i) {  // at most 20 s
      st.source_timestamp_ns(0);
      writer->write(st);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  std::uint32_t refused = 0;
  std::uint64_t received = 0;
  for (int r = 0; r < 8; ++r) {
    dds::Participant reader_side(options(bed_name(8)));
    auto reader = reader_side.make_reader<msg::StimulatorStatus>(topics::kStimStatus, {});
    reader->wait_for_matched(1, std::chrono::seconds(5));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    refused += reader->counters().rejected.load();
    received += reader->counters().samples.load();
  }
  stop = true;
  pump.join();
  EXPECT_GT(received, 0u);
  EXPECT_EQ(refused, 0u) << "samples refused by late readers of a writer keeping "
                         << dds::kWriterRepairDepth;
}

TEST(DdsInstances, ReaderLimitsAreConsistent) {
  // Fast DDS refuses a reader whose max_samples < max_instances x max_samples_per_instance.
  for (const auto* t : topics::all_topics()) {
    for (const bool every_bed : {false, true}) {
      for (const auto& q :
           {dds::reader_qos(t->qos, every_bed), dds::archive_reader_qos(t->qos, every_bed)}) {
        const auto& rl = q.resource_limits();
        EXPECT_GE(rl.max_instances,
                  every_bed ? dds::kMaxBeds * dds::kMaxKeysPerBed : dds::kMaxKeysPerBed)
            << t->name;
        EXPECT_GE(rl.max_samples_per_instance, q.history().depth) << t->name;
        // Fast DDS refuses a sample while held + missing changes of its writer reach max_samples:
        // room for a writer's whole repair history missing, beyond every key's depth.
        EXPECT_GE(rl.max_samples,
                  rl.max_instances * rl.max_samples_per_instance + dds::kWriterRepairDepth)
            << t->name;
      }
    }
  }
}

}  // namespace
