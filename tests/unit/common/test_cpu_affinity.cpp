// --cpus LIST: node::parse_cpu_list (what a deployment may name) and node::set_cpu_affinity (that
// the kernel then runs the thread on exactly those CPUs).
#include <gtest/gtest.h>
#include <sched.h>
#include <unistd.h>

#include <string>
#include <thread>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/node.hpp"

namespace rehab {
namespace {

std::string usage_error(const std::string& list, int count) {
  try {
    node::parse_cpu_list(list, count);
  } catch (const cli::UsageError& e) {
    return e.what();
  }
  return "";
}

TEST(CpuList, SinglesRangesAndDuplicatesComeOutSortedOnce) {
  EXPECT_EQ(node::parse_cpu_list("0", 2), (std::vector<int>{0}));
  EXPECT_EQ(node::parse_cpu_list("1", 2), (std::vector<int>{1}));
  EXPECT_EQ(node::parse_cpu_list("3,0-1", 4), (std::vector<int>{0, 1, 3}));
  EXPECT_EQ(node::parse_cpu_list("2-3,3,1-2", 4), (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(node::parse_cpu_list("5-5", 8), (std::vector<int>{5}));
}

TEST(CpuList, RefusesWhatIsNotAListOfThisHostsCpus) {
  EXPECT_NE(usage_error("2", 2).find("CPU 2 does not exist (this host has CPUs 0-1)"),
            std::string::npos)
      << usage_error("2", 2);
  EXPECT_NE(usage_error("0-4", 2).find("CPU 4 does not exist"), std::string::npos);
  EXPECT_NE(usage_error("1-0", 2).find("range '1-0' is backwards"), std::string::npos);
  EXPECT_NE(usage_error("a", 2).find("'a' is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("-1", 2).find("'' is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("0,", 2).find("'' is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("0,,1", 2).find("'' is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("", 2).find("is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("0 ", 2).find("'0 ' is not a CPU number"), std::string::npos);
  EXPECT_NE(usage_error("99999", 2).find("is not a CPU number"), std::string::npos);
  // Every message starts with the option and the whole list, so a deployment's line can be found.
  EXPECT_EQ(usage_error("1-0", 2).rfind("--cpus: '1-0': ", 0), 0u) << usage_error("1-0", 2);
}

// Applied in a thread of its own, so that the test process keeps its CPUs.
TEST(CpuList, SetCpuAffinityRestrictsTheThreadToTheListedCpu) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  ASSERT_EQ(::sched_getaffinity(0, sizeof(allowed), &allowed), 0);
  int last = -1;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &allowed)) last = c;
  }
  ASSERT_GE(last, 0);
  std::string why = "not run";
  cpu_set_t after;
  CPU_ZERO(&after);
  int ran_on = -1;
  std::thread t([&] {
    why = node::set_cpu_affinity(std::to_string(last));
    ::sched_getaffinity(0, sizeof(after), &after);
    std::this_thread::yield();
    ran_on = ::sched_getcpu();
  });
  t.join();
  EXPECT_EQ(why, "");
  EXPECT_EQ(CPU_COUNT(&after), 1);
  EXPECT_TRUE(CPU_ISSET(last, &after));
  EXPECT_EQ(ran_on, last);
  // A thread created afterwards by the pinned one inherits it (so do Fast DDS's threads).
  int child_count = 0;
  bool child_on_last = false;
  std::thread parent([&] {
    node::set_cpu_affinity(std::to_string(last));
    std::thread child([&] {
      cpu_set_t s;
      CPU_ZERO(&s);
      ::sched_getaffinity(0, sizeof(s), &s);
      child_count = CPU_COUNT(&s);
      child_on_last = CPU_ISSET(last, &s);
    });
    child.join();
  });
  parent.join();
  EXPECT_EQ(child_count, 1);
  EXPECT_TRUE(child_on_last);
}

}  // namespace
}  // namespace rehab
