// Command-line parsing shared by every executable: --help, unknown options, missing values,
// positionals, the --x=value form, ranged numbers, and the exit codes of guarded_main.
#include <gtest/gtest.h>

#include <functional>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

#include "rehab/common/cli.hpp"
#include "rehab/common/config.hpp"

namespace {

using rehab::cli::ArgParser;
using rehab::cli::UsageError;

// Owns the strings an argv points into.
class Argv {
 public:
  Argv(std::initializer_list<std::string> args) : storage_(args) {
    for (auto& s : storage_) pointers_.push_back(s.data());
  }
  int argc() const { return static_cast<int>(pointers_.size()); }
  char** argv() { return pointers_.data(); }

 private:
  std::vector<std::string> storage_;
  std::vector<char*> pointers_;
};

ArgParser make_parser() {
  ArgParser p("tool", "A tool that does one thing.");
  p.required("--config", "FILE", "configuration file")
      .option("--bed", "ID", "bed id", std::string("bed1"))
      .option("--domain", "N", "DDS domain")
      .option("--gain", "X", "gain")
      .flag("--verbose", "more output");
  return p;
}

std::string usage_error(ArgParser& p, Argv args) {
  try {
    p.parse(args.argc(), args.argv());
  } catch (const UsageError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected UsageError";
  return "";
}

TEST(ArgParser, HelpReturnsFalseAndPrintsUsage) {
  for (const std::string h : {"--help", "-h"}) {
    auto p = make_parser();
    Argv a{"tool", h};
    testing::internal::CaptureStdout();
    const bool go_on = p.parse(a.argc(), a.argv());
    const std::string out = testing::internal::GetCapturedStdout();
    EXPECT_FALSE(go_on) << h;
    EXPECT_EQ(out, p.help());
    EXPECT_EQ(out.rfind("usage: tool", 0), 0u) << out;
  }
}

TEST(ArgParser, HelpWinsOverMissingRequiredOptionsAndLaterErrors) {
  auto p = make_parser();
  Argv a{"tool", "--help", "--no-such-option"};
  testing::internal::CaptureStdout();
  EXPECT_FALSE(p.parse(a.argc(), a.argv()));
  testing::internal::GetCapturedStdout();
}

TEST(ArgParser, HelpTextListsOptionsRequiredAndDefaults) {
  ArgParser p("tool", "Summary line.");
  p.positional("INPUT", "input file").positional("OUTPUT", "output file", false);
  p.required("--config", "FILE", "configuration file")
      .option("--bed", "ID", "bed id", std::string("b7"));
  const auto h = p.help();
  EXPECT_NE(h.find("usage: tool INPUT [OUTPUT] [options]"), std::string::npos) << h;
  EXPECT_NE(h.find("Summary line."), std::string::npos);
  EXPECT_NE(h.find("--config FILE\n      configuration file (required)"), std::string::npos) << h;
  EXPECT_NE(h.find("--bed ID\n      bed id (default: b7)"), std::string::npos) << h;
  EXPECT_NE(h.find("--help\n"), std::string::npos);
}

TEST(ArgParser, ValuesFlagsAndDefaults) {
  auto p = make_parser();
  Argv a{"tool", "--config", "a.json", "--verbose", "--domain", "42"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_EQ(p.get("--config"), "a.json");
  EXPECT_TRUE(p.get_flag("--verbose"));
  EXPECT_EQ(p.get_int("--domain", 0, 232), 42);
  EXPECT_EQ(p.get("--bed"), "bed1");  // default applied
  EXPECT_TRUE(p.has("--bed"));
  EXPECT_FALSE(p.has("--gain"));  // no default, not given
  EXPECT_EQ(p.get("--gain"), "");
}

TEST(ArgParser, FlagAbsentIsFalse) {
  auto p = make_parser();
  Argv a{"tool", "--config", "a.json"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_FALSE(p.get_flag("--verbose"));
}

TEST(ArgParser, EqualsForm) {
  auto p = make_parser();
  Argv a{"tool", "--config=dir/a=b.json", "--bed=", "--domain=7"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_EQ(p.get("--config"), "dir/a=b.json");  // split at the first '='
  EXPECT_EQ(p.get("--bed"), "");                 // an explicit empty value, not the default
  EXPECT_EQ(p.get_int("--domain", 0, 232), 7);
}

TEST(ArgParser, LastOccurrenceWins) {
  auto p = make_parser();
  Argv a{"tool", "--config", "a.json", "--config", "b.json"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_EQ(p.get("--config"), "b.json");
}

TEST(ArgParser, UnknownOptionIsNamed) {
  auto p = make_parser();
  EXPECT_EQ(usage_error(p, {"tool", "--config", "a", "--verbsoe"}),
            "unknown option '--verbsoe' (see 'tool --help')");
  auto q = make_parser();
  EXPECT_EQ(usage_error(q, {"tool", "--colour=red"}),
            "unknown option '--colour' (see 'tool --help')");
}

TEST(ArgParser, MissingValueAtTheEnd) {
  auto p = make_parser();
  EXPECT_EQ(usage_error(p, {"tool", "--config"}), "option '--config' needs a value (FILE)");
}

TEST(ArgParser, AnOptionIsNotTakenAsTheValueOfTheOneBefore) {
  auto p = make_parser();
  EXPECT_EQ(usage_error(p, {"tool", "--config", "--verbose"}),
            "option '--config' needs a value (FILE)");
  auto q = make_parser();
  EXPECT_EQ(usage_error(q, {"tool", "--config", "-h"}), "option '--config' needs a value (FILE)");
  // A negative number is still a value; a value starting with "--" can be given as --x=--y.
  auto r = make_parser();
  Argv a{"tool", "--config=--odd", "--gain", "-3.5"};
  ASSERT_TRUE(r.parse(a.argc(), a.argv()));
  EXPECT_EQ(r.get("--config"), "--odd");
  EXPECT_EQ(r.get_double("--gain", -10, 10), -3.5);
}

TEST(ArgParser, FlagWithValueIsRejected) {
  auto p = make_parser();
  EXPECT_EQ(usage_error(p, {"tool", "--config", "a", "--verbose=yes"}),
            "option '--verbose' takes no value");
}

TEST(ArgParser, RequiredOptionMissing) {
  auto p = make_parser();
  EXPECT_EQ(usage_error(p, {"tool", "--verbose"}), "missing required option --config FILE");
}

TEST(ArgParser, Positionals) {
  ArgParser p("rehab launch", "Starts a deployment.");
  p.positional("DEPLOYMENT", "deployment file").positional("EXTRA", "optional", false);
  p.option("--domain", "N", "domain");
  Argv a{"rehab launch", "dep.json", "--domain", "3"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_EQ(p.get("DEPLOYMENT"), "dep.json");
  EXPECT_FALSE(p.has("EXTRA"));

  ArgParser q = p;
  EXPECT_EQ(usage_error(q, {"rehab launch", "--domain", "3"}),
            "missing argument DEPLOYMENT (see 'rehab launch --help')");
  ArgParser r = p;
  EXPECT_EQ(usage_error(r, {"rehab launch", "a", "b", "c"}),
            "unexpected argument 'c' (see 'rehab launch --help')");
  ArgParser s = p;
  Argv b{"rehab launch", "a", "b"};
  ASSERT_TRUE(s.parse(b.argc(), b.argv()));
  EXPECT_EQ(s.get("EXTRA"), "b");
}

TEST(ArgParser, GetIntRangeAndSyntax) {
  ArgParser p("tool", "s");
  p.option("--n", "N", "n");
  const auto parse_n = [&](const std::string& v) {
    ArgParser q = p;
    Argv a{"tool", "--n", v};
    q.parse(a.argc(), a.argv());
    return q;
  };
  EXPECT_EQ(parse_n("0").get_int("--n", 0, 99), 0);
  EXPECT_EQ(parse_n("99").get_int("--n", 0, 99), 99);
  EXPECT_EQ(parse_n("-5").get_int("--n", -5, 5), -5);
  for (const std::string bad :
       {"100", "-1", "12abc", "1.5", "1e3", "", "abc", "99999999999999999999"}) {
    try {
      parse_n(bad).get_int("--n", 0, 99);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const UsageError& e) {
      EXPECT_EQ(std::string(e.what()), "option --n: '" + bad + "' is not an integer in [0, 99]");
    }
  }
}

TEST(ArgParser, GetIntOfAnAbsentOptionIsAnError) {
  ArgParser p("tool", "s");
  p.option("--n", "N", "n");
  Argv a{"tool"};
  ASSERT_TRUE(p.parse(a.argc(), a.argv()));
  EXPECT_THROW(p.get_int("--n", 0, 10), UsageError);
}

TEST(ArgParser, GetDoubleRangeAndSyntax) {
  ArgParser p("tool", "s");
  p.option("--x", "X", "x");
  const auto parse_x = [&](const std::string& v) {
    ArgParser q = p;
    Argv a{"tool", "--x=" + v};
    q.parse(a.argc(), a.argv());
    return q;
  };
  EXPECT_EQ(parse_x("0.5").get_double("--x", 0.5, 2), 0.5);
  EXPECT_EQ(parse_x("2").get_double("--x", 0.5, 2), 2.0);
  EXPECT_EQ(parse_x("1e-1").get_double("--x", 0, 1), 0.1);
  for (const std::string bad :
       {"2.0000001", "0.4999", "nan", "inf", "-inf", "1e400", "1,5", "x", ""}) {
    try {
      parse_x(bad).get_double("--x", 0.5, 2);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const UsageError& e) {
      EXPECT_EQ(std::string(e.what()), "option --x: '" + bad + "' is not a number in [0.5, 2]");
    }
  }
}

TEST(GuardedMain, ExitCodes) {
  testing::internal::CaptureStderr();
  EXPECT_EQ(rehab::cli::guarded_main("p", [] { return 0; }), 0);
  EXPECT_EQ(rehab::cli::guarded_main("p", [] { return 5; }), 5);
  EXPECT_EQ(rehab::cli::guarded_main("p", []() -> int { throw UsageError("bad flag"); }), 2);
  EXPECT_EQ(rehab::cli::guarded_main(
                "p", []() -> int { throw rehab::config::ConfigError("f.json: at x: no"); }),
            3);
  EXPECT_EQ(rehab::cli::guarded_main("p", []() -> int { throw std::runtime_error("boom"); }), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("p: bad flag\n"), std::string::npos) << err;
  EXPECT_NE(err.find("p: configuration error: f.json: at x: no\n"), std::string::npos) << err;
  EXPECT_NE(err.find("p: error: boom\n"), std::string::npos) << err;
}

TEST(GuardedMain, UnknownFlagThroughParseExitsWith2) {
  testing::internal::CaptureStderr();
  const int code = rehab::cli::guarded_main("tool", [] {
    auto p = make_parser();
    Argv a{"tool", "--frobnicate"};
    return p.parse(a.argc(), a.argv()) ? 0 : 0;
  });
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 2);
  EXPECT_EQ(err, "tool: unknown option '--frobnicate' (see 'tool --help')\n");
}

}  // namespace
