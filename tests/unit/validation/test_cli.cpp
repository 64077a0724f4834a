// `rehab validate`: help, usage errors (exit 2) and the JSON output.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rehab::session {
int cli_main(int argc, char** argv);
}

namespace {

int run(std::vector<std::string> args) {
  args.insert(args.begin(), "validate");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return rehab::session::cli_main(static_cast<int>(argv.size()), argv.data());
}

TEST(ValidateCli, HelpForEveryVerb) {
  EXPECT_EQ(run({"--help"}), 0);
  EXPECT_EQ(run({"aan", "--help"}), 0);
  EXPECT_EQ(run({"clinical", "--help"}), 0);
  EXPECT_EQ(run({"oscs", "--help"}), 0);
}

TEST(ValidateCli, UsageErrorsExitTwo) {
  EXPECT_EQ(run({}), 2);
  EXPECT_EQ(run({"nonsense"}), 2);
  EXPECT_EQ(run({"aan", "--exercise", "knee-extension", "--bogus"}), 2);
  EXPECT_EQ(run({"aan"}), 2);  // --exercise is required
  EXPECT_EQ(run({"aan", "--exercise", "elbow"}), 2);
  EXPECT_EQ(run({"aan", "--exercise", "knee-extension", "--blanking", "maybe"}), 2);
  EXPECT_EQ(run({"aan", "--exercise", "knee-extension", "--participants", "0"}), 2);
  EXPECT_EQ(run({"aan", "--exercise", "knee-extension", "--seed", "-3"}), 2);
  EXPECT_EQ(run({"oscs", "--iterations", "x"}), 2);
  EXPECT_EQ(run({"clinical", "--unknown"}), 2);
}

TEST(ValidateCli, AanWritesBothBlankingRunsAsJson) {
  const std::string file = std::string(VALIDATION_TEST_WORK_DIR) + "/aan_cli.json";
  ASSERT_EQ(run({"aan", "--exercise", "ankle-dorsiflexion", "--participants", "1", "--seed", "4",
                 "--json", file}),
            0);
  std::ifstream in(file);
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j["runs"].size(), 2u);
  EXPECT_EQ(j["runs"][0]["blanking"], true);
  EXPECT_EQ(j["runs"][1]["blanking"], false);
  EXPECT_EQ(j["runs"][0]["total"], 80);
}

TEST(ValidateCli, OscsJson) {
  const std::string file = std::string(VALIDATION_TEST_WORK_DIR) + "/oscs_cli.json";
  ASSERT_EQ(run({"oscs", "--iterations", "3", "--json", file}), 0);
  std::ifstream in(file);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["iterations"].size(), 3u);
  EXPECT_EQ(j["pain_source"], "plant true pain");
}

}  // namespace
