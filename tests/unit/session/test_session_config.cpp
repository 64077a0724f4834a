// Session configuration: the examples load, and bad files are rejected naming file and JSON path.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "rehab/common/config.hpp"
#include "session_test_support.hpp"

namespace rehab::session {
namespace {

using rehab::config::ConfigError;

nlohmann::json example_json(const std::string& file) {
  return rehab::config::load_json_file(std::string(REHAB_SESSION_DEPLOY_DIR) + "/" + file);
}

std::string error_of(const nlohmann::json& j, const std::string& origin = "bad.json") {
  try {
    parse_session_config(j, origin);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SessionConfig, KneeExtensionExampleHasValidationValues) {
  const SessionConfig c = test::load_example("knee_extension_aan.json");
  EXPECT_EQ(c.protocol, Protocol::kAan);
  EXPECT_NEAR(c.aan.velocity_threshold_m_s, 0.020, 1e-12);  // 20 mm/s in the file
  EXPECT_DOUBLE_EQ(c.aan.wait_limit_s, 10.0);
  EXPECT_DOUBLE_EQ(c.aan.velocity_window_s, 2.0);
  ASSERT_EQ(c.fes_channels.size(), 1u);
  EXPECT_DOUBLE_EQ(c.fes_channels[0].parameters.frequency_hz, 30.0);
  EXPECT_DOUBLE_EQ(c.fes_channels[0].parameters.pulse_width_us, 300.0);
  EXPECT_TRUE(c.uses_path);
  EXPECT_FALSE(c.uses_pain);
}

TEST(SessionConfig, MainHybridExample) {
  const SessionConfig c = test::load_example("main_hybrid.json");
  EXPECT_EQ(c.protocol, Protocol::kHybrid);
  EXPECT_EQ(c.repetitions, 12);
  EXPECT_DOUBLE_EQ(c.aan.wait_limit_s, 5.0);
  EXPECT_EQ(c.exercise_name, "knee_extension");
  EXPECT_TRUE(c.uses_pain);
  EXPECT_EQ(c.pain.robot_action, PainRobotAction::kReduceRange);
  EXPECT_TRUE(c.relax_program.channels[0]);
  EXPECT_FALSE(c.pain_relief_program.channels[0]);
}

TEST(SessionConfig, ElbowOscsExampleConvertsDegrees) {
  const SessionConfig c = test::load_example("elbow_oscs.json");
  EXPECT_EQ(c.protocol, Protocol::kOscs);
  EXPECT_EQ(c.repetitions, 30);
  EXPECT_EQ(c.pain.activation, StimActivation::kAutomatic);
  EXPECT_TRUE(c.joints.joints[0].enabled);
  EXPECT_FALSE(c.joints.joints[1].enabled);
  EXPECT_NEAR(c.joints.joints[0].end_rad, 100.0 * 3.14159265358979 / 180.0, 1e-9);
  EXPECT_FALSE(c.uses_path);
}

TEST(SessionConfig, UnknownKeyNamesFileAndPath) {
  auto j = example_json("knee_extension_aan.json");
  j["aan"]["velocity_treshold_mm_s"] = 20.0;  // misspelt
  const std::string e = error_of(j);
  EXPECT_NE(e.find("bad.json"), std::string::npos) << e;
  EXPECT_NE(e.find("aan.velocity_treshold_mm_s"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
}

TEST(SessionConfig, OutOfRangeNamesPathAndRange) {
  auto j = example_json("knee_extension_aan.json");
  j["stimulation"]["fes_channels"][0]["pulse_width_us"] = 900.0;
  const std::string e = error_of(j);
  EXPECT_NE(e.find("stimulation.fes_channels[0].pulse_width_us"), std::string::npos) << e;
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  EXPECT_NE(e.find("[20, 300]"), std::string::npos) << e;
}

TEST(SessionConfig, MissingKeyNamesPath) {
  auto j = example_json("knee_extension_aan.json");
  j["exercise"]["path"].erase("eot_tolerance_m");
  const std::string e = error_of(j);
  EXPECT_NE(e.find("exercise.path.eot_tolerance_m"), std::string::npos) << e;
  EXPECT_NE(e.find("missing required key"), std::string::npos) << e;
}

TEST(SessionConfig, SectionOfAnotherProtocolIsRejected) {
  auto j = example_json("knee_extension_aan.json");
  j["pain"] = example_json("main_hybrid.json")["pain"];
  const std::string e = error_of(j);
  EXPECT_NE(e.find("at pain"), std::string::npos) << e;
  EXPECT_NE(e.find("not used by protocol \"aan\""), std::string::npos) << e;
}

TEST(SessionConfig, CrossFieldChecksNameTheKey) {
  auto j = example_json("main_hybrid.json");
  j["pain"]["hysteresis"] = 4.0;
  j["pain"]["threshold"] = 3.0;
  std::string e = error_of(j);
  EXPECT_NE(e.find("pain.hysteresis"), std::string::npos) << e;

  auto o = example_json("elbow_oscs.json");
  o["exercise"]["joints"][0]["end_deg"] = 150.0;  // beyond the exoskeleton's 130 degrees
  e = error_of(o);
  EXPECT_NE(e.find("exercise.joints[0].end_deg"), std::string::npos) << e;
  EXPECT_NE(e.find("[0, 130]"), std::string::npos) << e;

  o = example_json("elbow_oscs.json");
  o["exercise"]["joints"][0]["enabled"] = false;
  e = error_of(o);
  EXPECT_NE(e.find("at least one joint"), std::string::npos) << e;

  o = example_json("elbow_oscs.json");
  o["pain"]["pain_mode"] = "relax";
  e = error_of(o);
  EXPECT_NE(e.find("pain.pain_mode"), std::string::npos) << e;
}

TEST(SessionConfig, FileErrorsNameTheFileAndLine) {
  const std::string path = ::testing::TempDir() + "session_config_broken.json";
  {
    std::ofstream out(path);
    out << "{\n  \"name\": \"x\",\n  \"protocol\": \"aan\"\n  \"repetitions\": 3\n}\n";
  }
  try {
    load_session_config(path);
    FAIL() << "malformed JSON accepted";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path + ":4:"), std::string::npos) << what;
  }
  std::remove(path.c_str());
  EXPECT_THROW(load_session_config("/nonexistent/session.json"), ConfigError);
}

}  // namespace
}  // namespace rehab::session
