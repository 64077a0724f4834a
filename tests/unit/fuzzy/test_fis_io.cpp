#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "rehab/fuzzy/fis_io.hpp"
#include "rehab/fuzzy/generate.hpp"

namespace rehab::fuzzy {
namespace {

const std::string kTipper = REHAB_SHARED_DATA "/fis/tipper.fis";

// A small valid system; the malformed cases below each break one thing in it.
const char kValid[] = R"([System]
Name='mini'
Type='mamdani'
Version=2.0
NumInputs=1
NumOutputs=1
NumRules=2
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='x'
Range=[0 10]
NumMFs=2
MF1='lo':'trimf',[0 0 10]
MF2='hi':'trimf',[0 10 10]

[Output1]
Name='y'
Range=[0 1]
NumMFs=2
MF1='lo':'gaussmf',[0.2 0]
MF2='hi':'gaussmf',[0.2 1]

[Rules]
% low x gives low y
1, 1 (1) : 1
2, 2 (0.5) : 1
)";

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) s.replace(pos, from.size(), to);
  return s;
}

// Expects parse_fis to throw a FisError whose message contains each fragment.
void expect_error(const std::string& text, std::initializer_list<const char*> fragments) {
  try {
    parse_fis(text, "bad.fis");
    ADD_FAILURE() << "accepted:\n" << text;
  } catch (const FisError& e) {
    const std::string what = e.what();
    for (const char* f : fragments) EXPECT_NE(what.find(f), std::string::npos) << what;
  }
}

TEST(FisIo, ReadsTipper) {
  const FisSystem s = load_fis_file(kTipper);
  EXPECT_EQ(s.name, "tipper");
  ASSERT_EQ(s.inputs.size(), 2u);
  EXPECT_EQ(s.inputs[1].name, "food");
  EXPECT_EQ(s.inputs[1].mfs[0].type, MfType::kTrapmf);
  EXPECT_EQ(s.inputs[1].mfs[0].params, (std::vector<double>{0, 0, 1, 3}));
  ASSERT_EQ(s.rules.size(), 3u);
  EXPECT_EQ(s.rules[1].antecedent, (std::vector<int>{2, 0}));
  EXPECT_EQ(s.rules[0].connective, Connective::kOr);
  EXPECT_EQ(s.outputs[0].max, 30.0);
}

TEST(FisIo, CommentLinesAboveARuleAreItsRationale) {
  const FisSystem s = parse_fis(kValid);
  EXPECT_EQ(s.rules[0].rationale, "low x gives low y");
  EXPECT_EQ(s.rules[1].rationale, "");
  EXPECT_EQ(s.rules[1].weight, 0.5);
}

TEST(FisIo, EmptyCommentLinesAroundARationaleAreDropped) {
  // "%" lines before and after the text (as a rationale ending in an empty '#' line has): the
  // rationale is the text between, with its inner empty line, and survives a write and a read.
  const std::string text =
      replace(kValid, "% low x gives low y\n", "%\n# low x\n#\n% gives low y\n%\n#\n");
  const FisSystem s = parse_fis(text);
  EXPECT_EQ(s.rules[0].rationale, "low x\n\ngives low y");
  const FisSystem back = parse_fis(write_fis(s));
  EXPECT_TRUE(back == s) << write_fis(s);
  EXPECT_EQ(back.rules[0].rationale, s.rules[0].rationale);
}

TEST(FisIo, FisRoundTripIsExact) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    RandomFisOptions opt;
    opt.negate_consequents = true;
    FisSystem s = generate_random_fis(opt, seed);
    s.rules[0].rationale = "first line\nsecond line";
    const FisSystem back = parse_fis(write_fis(s));
    EXPECT_TRUE(back == s) << write_fis(s);
  }
  const FisSystem tipper = load_fis_file(kTipper);
  EXPECT_TRUE(parse_fis(write_fis(tipper)) == tipper);
}

TEST(FisIo, JsonRoundTripIsExact) {
  const FisSystem tipper = load_fis_file(kTipper);
  const std::string text = to_json(tipper).dump(2);
  EXPECT_TRUE(parse_fis_json(text) == tipper);
  FisSystem s = generate_random_fis(RandomFisOptions{}, 7);
  s.rules[2].rationale = "why";
  EXPECT_TRUE(fis_from_json(to_json(s)) == s);
}

TEST(FisIo, AJsonNumberBeyondADoubleIsAFisError) {
  // Found by fuzz_fis_json: nlohmann's out_of_range (406) escaped as another exception type.
  try {
    parse_fis_json(R"({"name": "x", "inputs": [{"min": 6e667}]})", "big.json");
    ADD_FAILURE() << "accepted";
  } catch (const FisError& e) {
    EXPECT_NE(std::string(e.what()).find("invalid JSON"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("6e667"), std::string::npos) << e.what();
  }
}

TEST(FisIo, JsonErrorsNameThePath) {
  nlohmann::json j = to_json(load_fis_file(kTipper));
  auto expect_json_error = [](const nlohmann::json& bad, const std::string& fragment) {
    try {
      fis_from_json(bad, "t.json");
      ADD_FAILURE() << "accepted " << bad.dump();
    } catch (const FisError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  nlohmann::json bad = j;
  bad["inputs"][1]["mfs"][0]["params"] = {0, 0, 1};
  expect_json_error(bad, "/inputs/1/mfs/0/params: trapmf needs 4 parameters");
  bad = j;
  bad["colour"] = "red";
  expect_json_error(bad, "unknown key 'colour'");
  bad = j;
  bad["rules"][0].erase("weight");
  expect_json_error(bad, "/rules/0: missing key 'weight'");
  bad = j;
  bad["rules"][0]["antecedent"] = {4, 1};
  expect_json_error(bad, "[Rules] rule 1: input 1 ('service') MF index 4 is out of range");
  bad = j;
  bad["and_method"] = "avg";
  expect_json_error(bad, "/and_method: 'avg' is not one of min, prod");
  EXPECT_THROW(parse_fis_json("{ not json"), FisError);
}

TEST(FisIo, MalformedFilesGiveSectionAndLine) {
  expect_error(replace(kValid, "[Rules]\n% low x gives low y\n1, 1 (1) : 1\n2, 2 (0.5) : 1\n", ""),
               {"bad.fis", "missing section [Rules]"});
  expect_error(replace(kValid, "[Output1]", "[Output2]"),
               {"bad.fis:21", "[Output2]", "out of range"});
  expect_error(replace(kValid, "[Output1]\nName='y'", "[Comment]\nName='y'"),
               {"bad.fis:21", "unknown section"});
  expect_error(replace(kValid, "NumInputs=1", "NumInputs=2"), {"missing section [Input2]"});
  expect_error(replace(kValid, "MF2='hi':'trimf',[0 10 10]", "MF2='hi':'trimf',[0 10]"),
               {"bad.fis:19", "[Input1] MF2 'hi'", "trimf needs 3 parameters [a b c], got 2"});
  expect_error(replace(kValid, "MF1='lo':'gaussmf',[0.2 0]", "MF1='lo':'gaussmf',[0 0]"),
               {"bad.fis:25", "[Output1] MF1 'lo'", "sigma != 0"});
  expect_error(replace(kValid, "MF1='lo':'trimf',[0 0 10]", "MF1='lo':'trimf',[0 x 10]"),
               {"bad.fis:18", "bad number", "'x'"});
  expect_error(replace(kValid, "MF1='lo':'trimf',[0 0 10]", "MF1='lo':'wavy',[0 0 10]"),
               {"bad.fis:18", "unknown MF type 'wavy'"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "3, 2 (0.5) : 1"),
               {"bad.fis:31", "[Rules] rule 2", "MF index 3 is out of range"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2, -5 (0.5) : 1"),
               {"bad.fis:31", "output 1 ('y') MF index -5 is out of range"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2 1, 2 (0.5) : 1"),
               {"bad.fis:31", "2 antecedent indices, the system has 1 inputs"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2, 2 (0.5) : 3"),
               {"bad.fis:31", "connective must be 1 (AND) or 2 (OR)"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2, 2 (1.5) : 1"),
               {"bad.fis:31", "weight must be within [0, 1]"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2.2, 2 (1) : 1"),
               {"bad.fis:31", "not an integer", "hedges"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "0, 2 (1) : 1"),
               {"bad.fis:31", "every antecedent is 0"});
  expect_error(replace(kValid, "2, 2 (0.5) : 1", "2 2 0.5 1"), {"bad.fis:31", "must be written"});
  expect_error(replace(kValid, "NumRules=2", "NumRules=3"), {"bad.fis:7", "NumRules=3", "2 rules"});
  expect_error(replace(kValid, "NumMFs=2\nMF1='lo':'trimf'", "NumMFs=3\nMF1='lo':'trimf'"),
               {"bad.fis:17", "NumMFs=3 but 2 MF lines"});
  expect_error(replace(kValid, "Range=[0 10]", "Range=[10 0]"),
               {"bad.fis:14", "[Input1] 'x' Range=[10 0]", "min < max"});
  expect_error(replace(kValid, "Range=[0 10]", "Range=[0 nan]"), {"bad.fis:16", "finite"});
  expect_error(replace(kValid, "AndMethod='min'", "AndMethod='mean'"),
               {"bad.fis:8", "AndMethod must be 'min' or 'prod'"});
  expect_error(replace(kValid, "DefuzzMethod='centroid'", "DefuzzMethod='wtaver'"),
               {"[System]", "only valid for Sugeno"});
  expect_error(replace(kValid, "Version=2.0", "Colour=blue"),
               {"bad.fis:4", "unknown key 'Colour'"});
  expect_error(replace(kValid, "MF2='hi':'gaussmf',[0.2 1]", "MF2='lo':'gaussmf',[0.2 1]"),
               {"bad.fis:26", "used twice"});
  expect_error("", {"missing section [System]"});
  expect_error("hello\n", {"bad.fis:1", "expected a section header"});
  expect_error(std::string("[System]\n\x01\xff=\0\n", 14), {"bad.fis:2"});
}

TEST(FisIo, SugenoSystemsAreRead) {
  std::string sugeno = replace(kValid, "Type='mamdani'", "Type='sugeno'");
  sugeno = replace(sugeno, "DefuzzMethod='centroid'", "DefuzzMethod='wtaver'");
  sugeno = replace(sugeno, "MF1='lo':'gaussmf',[0.2 0]", "MF1='lo':'constant',[0.1]");
  expect_error(sugeno, {"bad.fis:26", "Sugeno outputs must be constant or linear"});
  sugeno = replace(sugeno, "MF2='hi':'gaussmf',[0.2 1]", "MF2='hi':'linear',[0.05 0.2]");
  const FisSystem s = parse_fis(sugeno);
  EXPECT_EQ(s.type, FisType::kSugeno);
  EXPECT_EQ(s.outputs[0].mfs[1].type, MfType::kLinear);
  expect_error(replace(sugeno, "2, 2 (0.5) : 1", "2, -2 (0.5) : 1"),
               {"Sugeno consequent cannot be negated"});
}

TEST(FisIo, MissingFileIsAClearError) {
  try {
    load_fis_file("/nonexistent/x.fis");
    FAIL();
  } catch (const FisError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.fis: cannot open"), std::string::npos);
  }
}

}  // namespace
}  // namespace rehab::fuzzy
