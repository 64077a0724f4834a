// Strict JSON configuration: every key typed and range-checked, unknown and missing keys rejected,
// and every error naming the file, the JSON path and what was allowed.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "rehab/common/config.hpp"

namespace {

using nlohmann::json;
using rehab::config::ConfigError;
using rehab::config::JsonObject;

// The message of the ConfigError thrown by `body`; fails the test when nothing (or something
// else) is thrown.
std::string config_error(const std::function<void()>& body) {
  try {
    body();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ConfigError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected ConfigError, nothing thrown";
  return "";
}

std::string write_file(const std::string& name, const std::string& content) {
  const std::string path = std::string(COMMON_TEST_WORK_DIR) + "/" + name;
  std::ofstream(path, std::ios::binary) << content;
  return path;
}

// ---------------------------------------------------------------------------------------------
// Parsing and files

TEST(ParseJson, ValidTextParses) {
  const auto j = rehab::config::parse_json_text(R"({"a": 1, "b": [true, "x"]})", "t.json");
  EXPECT_EQ(j.at("a").get<int>(), 1);
  EXPECT_EQ(j.at("b").at(1).get<std::string>(), "x");
}

TEST(ParseJson, ErrorNamesOriginLineAndColumn) {
  // The stray ']' is line 3, column 8.
  const std::string text = "{\n  \"a\": 1,\n  \"b\": ]\n}\n";
  const auto msg = config_error([&] { rehab::config::parse_json_text(text, "bed.json"); });
  EXPECT_EQ(msg.rfind("bed.json:3:8: malformed JSON", 0), 0u) << msg;
  EXPECT_NE(msg.find("syntax error"), std::string::npos) << msg;
}

TEST(ParseJson, ErrorOnFirstCharacterIsLine1Column1) {
  const auto msg = config_error([] { rehab::config::parse_json_text("]", "x.json"); });
  EXPECT_EQ(msg.rfind("x.json:1:1:", 0), 0u) << msg;
}

TEST(ParseJson, ColumnCountsFromTheLastNewline) {
  // Missing comma: the unexpected token is the second key "b" on line 2, columns 3-5; the parser
  // reports the last character it read, the closing quote.
  const std::string text = "{\"a\": 1\n  \"b\": 2}";
  const auto msg = config_error([&] { rehab::config::parse_json_text(text, "c.json"); });
  EXPECT_EQ(msg.rfind("c.json:2:5:", 0), 0u) << msg;
}

TEST(ParseJson, TruncatedTextIsAnError) {
  const auto msg = config_error([] { rehab::config::parse_json_text("{\"a\": [1, 2", "t.json"); });
  EXPECT_EQ(msg.rfind("t.json:1:", 0), 0u) << msg;
  EXPECT_NE(msg.find("malformed JSON"), std::string::npos) << msg;
}

TEST(ParseJson, EmptyTextIsAnError) {
  const auto msg = config_error([] { rehab::config::parse_json_text("", "<stdin>"); });
  EXPECT_EQ(msg.rfind("<stdin>:1:1:", 0), 0u) << msg;
}

TEST(Files, ReadTextFileReturnsExactBytes) {
  const std::string content = "line 1\r\nline 2\n\0tail";
  const auto path = write_file("bytes.txt", content);
  EXPECT_EQ(rehab::config::read_text_file(path), content);
}

TEST(Files, AWritableFolderIsProbedNotGuessed) {
  namespace fs = std::filesystem;
  using rehab::config::writable_folder_problem;
  const std::string work = COMMON_TEST_WORK_DIR;
  EXPECT_EQ(writable_folder_problem(work), "");
  // Not there yet, but creatable under an existing folder; the probe leaves nothing behind.
  EXPECT_EQ(writable_folder_problem(work + "/not/yet/there"), "");
  EXPECT_FALSE(fs::exists(work + "/not"));
  for (const auto& entry : fs::directory_iterator(work)) {
    EXPECT_EQ(entry.path().filename().string().rfind(".rehab-write-probe", 0), std::string::npos);
  }
  const auto file = write_file("plain_file", "x");
  EXPECT_EQ(writable_folder_problem(file), file + " is not a folder");
  EXPECT_EQ(writable_folder_problem(file + "/sub"), file + "/sub: " + file + " is not a folder");
  // A file system nobody may create files in, root included (permission bits would not stop root).
  const auto proc = writable_folder_problem("/proc/rehab-test-folder");
  EXPECT_EQ(proc.rfind("cannot create /proc/rehab-test-folder in /proc: ", 0), 0u) << proc;
}

TEST(Files, MissingFileNamesThePath) {
  const std::string path = std::string(COMMON_TEST_WORK_DIR) + "/does/not/exist.json";
  const auto msg = config_error([&] { rehab::config::read_text_file(path); });
  EXPECT_EQ(msg.rfind(path + ": cannot open file", 0), 0u) << msg;
  const auto msg2 = config_error([&] { rehab::config::load_json_file(path); });
  EXPECT_EQ(msg2, msg);
}

TEST(Files, LoadJsonFileNamesTheFileInParseErrors) {
  const auto path = write_file("broken.json", "{\n\"x\": tru\n}");
  const auto msg = config_error([&] { rehab::config::load_json_file(path); });
  EXPECT_EQ(msg.rfind(path + ":2:", 0), 0u) << msg;
}

TEST(Files, LoadJsonFileReadsAFile) {
  const auto path = write_file("good.json", "{\"rate\": 1000}");
  EXPECT_EQ(rehab::config::load_json_file(path).at("rate").get<int>(), 1000);
}

TEST(ResolveRelative, AbsolutePathIsKept) {
  EXPECT_EQ(rehab::config::resolve_relative("/etc/rehab/a.json", "/data/x.json"), "/data/x.json");
}

TEST(ResolveRelative, RelativePathIsResolvedAgainstTheConfigFolder) {
  EXPECT_EQ(rehab::config::resolve_relative("/etc/rehab/deploy/a.json", "x.json"),
            "/etc/rehab/deploy/x.json");
  EXPECT_EQ(rehab::config::resolve_relative("/etc/rehab/deploy/a.json", "../sessions/s.json"),
            "/etc/rehab/sessions/s.json");
  EXPECT_EQ(rehab::config::resolve_relative("/etc/rehab/deploy/a.json", "./b/./c.json"),
            "/etc/rehab/deploy/b/c.json");
}

TEST(ResolveRelative, RelativeConfigFileIsTakenFromTheWorkingDirectory) {
  const auto cwd = std::filesystem::current_path();
  EXPECT_EQ(rehab::config::resolve_relative("deploy/a.json", "b.json"),
            (cwd / "deploy" / "b.json").lexically_normal().string());
}

// ---------------------------------------------------------------------------------------------
// JsonObject

TEST(JsonObject, RejectsANonObject) {
  const json j = json::array({1, 2});
  const auto msg = config_error([&] { JsonObject o(j, "f.json"); });
  EXPECT_EQ(msg, "f.json: at the top level: expected an object, found an array");
  const json s = "text";
  const auto msg2 = config_error([&] { JsonObject o(s, "f.json", "emg"); });
  EXPECT_EQ(msg2, "f.json: at emg: expected an object, found the string \"text\"");
}

TEST(JsonObject, NumberBoundariesAreInclusive) {
  const json j = {{"lo", 0.5}, {"hi", 2.0}, {"mid", 1}};
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.number("lo", 0.5, 2.0), 0.5);
  EXPECT_EQ(o.number("hi", 0.5, 2.0), 2.0);
  EXPECT_EQ(o.number("mid", 0.5, 2.0), 1.0);  // an integer is a number
  o.finish();
}

TEST(JsonObject, NumberJustOutsideTheRangeIsRejectedWithTheRange) {
  const double above = std::nextafter(2.0, 3.0);
  const double below = std::nextafter(0.5, 0.0);
  const json j = {{"above", above}, {"below", below}};
  JsonObject o(j, "f.json", "trigger");
  const auto msg = config_error([&] { o.number("above", 0.5, 2.0); });
  EXPECT_NE(msg.find("f.json: at trigger.above: value"), std::string::npos) << msg;
  EXPECT_NE(msg.find("out of range; allowed [0.5, 2]"), std::string::npos) << msg;
  EXPECT_NE(config_error([&] { o.number("below", 0.5, 2.0); }).find("at trigger.below"),
            std::string::npos);
}

TEST(JsonObject, NumberOfTheWrongTypeIsRejected) {
  const json j = {{"s", "12"}, {"b", true}, {"n", nullptr}};
  JsonObject o(j, "f.json");
  EXPECT_EQ(config_error([&] { o.number("s", 0, 100); }),
            "f.json: at s: expected a number in [0, 100], found the string \"12\"");
  EXPECT_NE(config_error([&] { o.number("b", 0, 100); }).find("found a boolean"),
            std::string::npos);
  EXPECT_NE(config_error([&] { o.number("n", 0, 100); }).find("found null"), std::string::npos);
}

TEST(JsonObject, MissingKeyNamesWhatWasExpected) {
  const json j = json::object();
  JsonObject o(j, "f.json", "patient");
  EXPECT_EQ(config_error([&] { o.number("strength", 0, 1000); }),
            "f.json: at patient.strength: missing required key (expected a number in [0, 1000])");
  EXPECT_EQ(config_error([&] { o.boolean("on"); }),
            "f.json: at patient.on: missing required key (expected true or false)");
}

TEST(JsonObject, IntegerAcceptsWholeNumbersOnly) {
  const json j = json::parse(R"({"i": 7, "whole": 3.0, "frac": 3.5, "neg": -4, "str": "3"})");
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.integer("i", 0, 10), 7);
  EXPECT_EQ(o.integer("whole", 0, 10), 3);
  EXPECT_EQ(o.integer("neg", -4, 0), -4);
  const auto msg = config_error([&] { o.integer("frac", 0, 10); });
  EXPECT_NE(msg.find("at frac: expected an integer, found the number 3.5"), std::string::npos)
      << msg;
  EXPECT_NE(msg.find("allowed integers in [0, 10]"), std::string::npos) << msg;
  EXPECT_NE(config_error([&] { o.integer("str", 0, 10); }).find("expected an integer"),
            std::string::npos);
}

TEST(JsonObject, IntegerBoundaries) {
  const json j = {{"a", 1}, {"b", 8}, {"c", 0}, {"d", 9}};
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.integer("a", 1, 8), 1);
  EXPECT_EQ(o.integer("b", 1, 8), 8);
  EXPECT_NE(config_error([&] { o.integer("c", 1, 8); }).find("value 0 is out of range"),
            std::string::npos);
  EXPECT_NE(config_error([&] { o.integer("d", 1, 8); }).find("value 9 is out of range"),
            std::string::npos);
}

TEST(JsonObject, LargeIntegerBoundariesAreExact) {
  // Beyond 2^53 doubles cannot tell neighbouring integers apart: the range check must not
  // compare through double (the simulator's seed is bounded by 2^53).
  const std::int64_t max = std::int64_t(1) << 53;
  const json j = json::parse(R"({"at": 9007199254740992, "over": 9007199254740993,
                                 "big": 18446744073709551615, "low": -9223372036854775808})");
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.integer("at", 0, max), max);
  EXPECT_NE(config_error([&] { o.integer("over", 0, max); }).find("out of range"),
            std::string::npos);
  EXPECT_NE(config_error([&] {
              o.integer("big", 0, std::numeric_limits<std::int64_t>::max());
            }).find("out of range"),
            std::string::npos);
  EXPECT_EQ(o.integer("low", std::numeric_limits<std::int64_t>::min(), 0),
            std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(o.integer("over", 0, std::numeric_limits<std::int64_t>::max()), max + 1);
}

TEST(JsonObject, BooleanStringAndChoice) {
  const json j = {{"b", false}, {"bs", "true"}, {"s", "abc"},
                  {"sn", 5},    {"c", "notch"}, {"cx", "comb"}};
  JsonObject o(j, "f.json");
  EXPECT_FALSE(o.boolean("b"));
  EXPECT_EQ(config_error([&] { o.boolean("bs"); }),
            "f.json: at bs: expected true or false, found the string \"true\"");
  EXPECT_EQ(o.string("s"), "abc");
  EXPECT_EQ(config_error([&] { o.string("sn"); }),
            "f.json: at sn: expected a string, found the number 5");
  EXPECT_EQ(o.choice("c", {"notch", "bandstop", "none"}), "notch");
  EXPECT_EQ(
      config_error([&] {
        o.choice("cx", {"notch", "bandstop", "none"});
      }),
      "f.json: at cx: value \"comb\" is not allowed; allowed: \"notch\", \"bandstop\", \"none\"");
}

TEST(JsonObject, NestedObjectsCarryTheirPath) {
  const json j = json::parse(R"({"emg": {"filter": {"order": 11}}})");
  JsonObject root(j, "sim.json");
  auto emg = root.object("emg");
  auto filter = emg.object("filter");
  EXPECT_EQ(filter.path(), "emg.filter");
  EXPECT_EQ(filter.file(), "sim.json");
  EXPECT_EQ(config_error([&] {
              filter.integer("order", 1, 10);
            }).rfind("sim.json: at emg.filter.order: ", 0),
            0u);
  const json k = {{"emg", 3}};
  JsonObject r2(k, "sim.json");
  EXPECT_EQ(config_error([&] { r2.object("emg"); }),
            "sim.json: at emg: expected an object, found the number 3");
}

TEST(JsonObject, ObjectsCountAndElementPaths) {
  const json j = json::parse(R"({"joints": [{"name": "a"}, {"name": 2}], "none": []})");
  JsonObject o(j, "robot.json");
  const auto joints = o.objects("joints", 1, 2);
  ASSERT_EQ(joints.size(), 2u);
  EXPECT_EQ(joints[1].path(), "joints[1]");
  auto second = joints[1];
  EXPECT_EQ(config_error([&] { second.string("name"); }),
            "robot.json: at joints[1].name: expected a string, found the number 2");
  EXPECT_EQ(config_error([&] { o.objects("joints", 3, 8); }),
            "robot.json: at joints: has 2 entries; allowed 3 to 8");
  EXPECT_EQ(config_error([&] { o.objects("none", 1, 8); }),
            "robot.json: at none: has 0 entries; allowed 1 to 8");
  const json bad = json::parse(R"({"joints": [{"name": "a"}, 7]})");
  JsonObject ob(bad, "robot.json");
  EXPECT_EQ(config_error([&] { ob.objects("joints", 1, 8); }),
            "robot.json: at joints[1]: expected an object, found the number 7");
}

TEST(JsonObject, NumbersCheckEveryElement) {
  const json j =
      json::parse(R"({"ok": [0, 40, 80], "high": [10, 80.5], "str": [1, "2"], "many": [1, 2, 3]})");
  JsonObject o(j, "stim.json");
  EXPECT_EQ(o.numbers("ok", 1, 4, 0, 80), (std::vector<double>{0, 40, 80}));
  EXPECT_EQ(config_error([&] { o.numbers("high", 1, 4, 0, 80); }),
            "stim.json: at high[1]: value 80.5 is out of range; allowed [0, 80]");
  EXPECT_EQ(config_error([&] { o.numbers("str", 1, 4, 0, 80); }),
            "stim.json: at str[1]: expected a number, found the string \"2\"");
  EXPECT_EQ(config_error([&] { o.numbers("many", 1, 2, 0, 80); }),
            "stim.json: at many: has 3 entries; allowed 1 to 2");
}

TEST(JsonObject, StringsCheckEveryElement) {
  const json j = json::parse(R"({"s": ["a", "b"], "bad": ["a", false]})");
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.strings("s", 0, 2), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(config_error([&] { o.strings("bad", 0, 5); }),
            "f.json: at bad[1]: expected a string, found a boolean");
  EXPECT_EQ(config_error([&] { o.strings("s", 3, 5); }),
            "f.json: at s: has 2 entries; allowed 3 to 5");
}

TEST(JsonObject, OptionalKeysAbsentPresentAndOutOfRange) {
  const json j = {{"n", 5.0}, {"i", 12}, {"s", "x"}, {"b", true}};
  JsonObject o(j, "f.json");
  EXPECT_EQ(o.optional_number("n", 0, 10), 5.0);
  EXPECT_EQ(o.optional_number("absent_n", 0, 10), std::nullopt);
  EXPECT_EQ(o.optional_string("s"), "x");
  EXPECT_EQ(o.optional_string("absent_s"), std::nullopt);
  EXPECT_EQ(o.optional_boolean("b"), true);
  EXPECT_EQ(o.optional_boolean("absent_b"), std::nullopt);
  EXPECT_EQ(o.optional_integer("absent_i", 0, 10), std::nullopt);
  EXPECT_NE(
      config_error([&] { o.optional_integer("i", 0, 10); }).find("at i: value 12 is out of range"),
      std::string::npos);
  o.finish();  // every present key was read
}

TEST(JsonObject, FinishRejectsAnUnreadKeyAndListsTheKnownOnes) {
  const json j = json::parse(R"({"rate": 1000, "chanels": 2, "gain": 1})");
  JsonObject o(j, "gw.json", "emg");
  o.number("rate", 200, 10000);
  o.optional_integer("channels", 1, 8);  // absent: known but not present
  o.number("gain", 0, 10);
  EXPECT_EQ(config_error([&] { o.finish(); }),
            "gw.json: at emg.chanels: unknown key; allowed keys here: channels, gain, rate");
}

TEST(JsonObject, FinishOnAnObjectWithNothingRead) {
  const json j = {{"x", 1}};
  JsonObject o(j, "f.json");
  EXPECT_EQ(config_error([&] { o.finish(); }),
            "f.json: at x: unknown key; allowed keys here: (none)");
  // has() is only a question: it does not make a key known.
  EXPECT_TRUE(o.has("x"));
  EXPECT_FALSE(o.has("y"));
  EXPECT_THROW(o.finish(), ConfigError);
}

TEST(JsonObject, RawAndFail) {
  const json j = json::parse(R"({"args": {"free": [1, 2]}, "v": 1})");
  JsonObject o(j, "d.json", "hosts[0]");
  EXPECT_EQ(o.raw("args").at("free").size(), 2u);
  EXPECT_EQ(config_error([&] { o.raw("missing"); }),
            "d.json: at hosts[0].missing: missing required key (expected a value)");
  EXPECT_EQ(config_error([&] { o.fail("v", "must be greater than min_position"); }),
            "d.json: at hosts[0].v: must be greater than min_position");
}

}  // namespace

namespace {

TEST(ParseJson, ADuplicateKeyIsRefusedNamedWhereItIs) {
  // The second ceiling would otherwise silently win.
  auto msg = config_error([] {
    rehab::config::parse_json_text(
        R"({"amplitude_ceiling": [40, 40], "amplitude_ceiling": [100, 100]})", "stim.json");
  });
  EXPECT_EQ(msg,
            "stim.json: at amplitude_ceiling: duplicate key 'amplitude_ceiling' (each key once per "
            "object: a "
            "second one would silently replace the first)");
  msg = config_error([] {
    rehab::config::parse_json_text(
        R"({"stimulation": {"fes_channels": [{"channel": 1}, {"channel": 2, "muscle": "q", "channel": 3}]}})",
        "s.json");
  });
  EXPECT_EQ(msg.rfind("s.json: at stimulation.fes_channels[].channel: duplicate key 'channel'", 0),
            0u)
      << msg;
  // The same key in two objects is no duplicate.
  const auto j = rehab::config::parse_json_text(
      R"({"a": {"x": 1}, "b": {"x": 2}, "x": [{"x": 3}, {"x": 4}]})", "t");
  EXPECT_EQ(j["x"][1]["x"], 4);
}

TEST(ParseJson, ANumberBeyondADoubleIsNamedByItsKey) {
  const auto msg = config_error(
      [] { rehab::config::parse_json_text("{\"robot\": {\"max_speed\": 1e309}}", "robot.json"); });
  EXPECT_EQ(msg.rfind("robot.json: at robot.max_speed: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("1e309"), std::string::npos) << msg;
}

TEST(ReadTextFile, ADeviceOrAFifoIsRefusedNotReadWithoutEnd) {
  auto msg = config_error([] { rehab::config::read_text_file("/dev/zero"); });
  EXPECT_EQ(msg, "/dev/zero: not a regular file");
  const std::string fifo = std::string(COMMON_TEST_WORK_DIR) + "/config.fifo";
  std::remove(fifo.c_str());
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  msg = config_error([&] { rehab::config::read_text_file(fifo); });
  EXPECT_EQ(msg, fifo + ": not a regular file");
  std::remove(fifo.c_str());
  // Larger than a configuration may be.
  const std::string big = std::string(COMMON_TEST_WORK_DIR) + "/big.json";
  {
    std::ofstream out(big, std::ios::binary);
    out.seekp(static_cast<std::streamoff>(rehab::config::kMaxTextFileBytes));
    out.put('x');
  }
  msg = config_error([&] { rehab::config::read_text_file(big); });
  EXPECT_NE(msg.find("larger than a configuration may be"), std::string::npos) << msg;
  std::remove(big.c_str());
}

}  // namespace
