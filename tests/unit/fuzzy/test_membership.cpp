#include <gtest/gtest.h>

#include <cmath>

#include "rehab/fuzzy/membership.hpp"

namespace rehab::fuzzy {
namespace {

double mu(MfType t, std::vector<double> p, double x) { return mf_value(t, p.data(), x); }

TEST(Membership, GaussmfPeakAndOneSigma) {
  EXPECT_DOUBLE_EQ(mu(MfType::kGaussmf, {2.0, 5.0}, 5.0), 1.0);
  EXPECT_NEAR(mu(MfType::kGaussmf, {2.0, 5.0}, 7.0), std::exp(-0.5), 1e-15);
  EXPECT_NEAR(mu(MfType::kGaussmf, {2.0, 5.0}, 1.0), std::exp(-2.0), 1e-15);
}

TEST(Membership, TrimfSlopesAndShoulders) {
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 5, 10}, 2.5), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 5, 10}, 7.5), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 5, 10}, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 5, 10}, 11.0), 0.0);
  // Degenerate left side (a == b): a left shoulder, 1 at the peak.
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 0, 10}, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrimf, {0, 0, 10}, 5.0), 0.5);
}

TEST(Membership, TrapmfPlateauAndShoulder) {
  EXPECT_DOUBLE_EQ(mu(MfType::kTrapmf, {0, 0, 1, 3}, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrapmf, {0, 0, 1, 3}, 2.0), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrapmf, {0, 0, 1, 3}, 3.5), 0.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrapmf, {2, 4, 6, 8}, 3.0), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kTrapmf, {2, 4, 6, 8}, 5.0), 1.0);
}

TEST(Membership, Gauss2mfPlateauBetweenCentres) {
  const std::vector<double> p = {1.0, 3.0, 2.0, 6.0};
  EXPECT_DOUBLE_EQ(mu(MfType::kGauss2mf, p, 4.5), 1.0);
  EXPECT_NEAR(mu(MfType::kGauss2mf, p, 2.0), std::exp(-0.5), 1e-15);
  EXPECT_NEAR(mu(MfType::kGauss2mf, p, 8.0), std::exp(-0.5), 1e-15);
}

TEST(Membership, BellSigmoidAndProducts) {
  EXPECT_DOUBLE_EQ(mu(MfType::kGbellmf, {2, 4, 6}, 8.0), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kGbellmf, {2, 4, 6}, 6.0), 1.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kSigmf, {2, 4}, 4.0), 0.5);
  EXPECT_NEAR(mu(MfType::kSigmf, {2, 4}, 5.0), 1.0 / (1.0 + std::exp(-2.0)), 1e-15);
  const double s1 = 1.0 / (1.0 + std::exp(-5.0 * (7.0 - 2.0)));
  const double s2 = 1.0 / (1.0 + std::exp(-5.0 * (7.0 - 7.0)));
  EXPECT_NEAR(mu(MfType::kDsigmf, {5, 2, 5, 7}, 7.0), std::fabs(s1 - s2), 1e-15);
  const double s3 = 1.0 / (1.0 + std::exp(2.0 * (7.0 - 7.0)));
  EXPECT_NEAR(mu(MfType::kPsigmf, {5, 2, -2, 7}, 7.0), s1 * s3, 1e-15);
}

TEST(Membership, ZSPiShapes) {
  EXPECT_DOUBLE_EQ(mu(MfType::kSmf, {1, 8}, 4.5), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kSmf, {1, 8}, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kSmf, {1, 8}, 9.0), 1.0);
  EXPECT_NEAR(mu(MfType::kSmf, {0, 4}, 1.0), 2.0 * 0.25 * 0.25, 1e-15);
  EXPECT_DOUBLE_EQ(mu(MfType::kZmf, {1, 8}, 4.5), 0.5);
  EXPECT_NEAR(mu(MfType::kZmf, {0, 4}, 3.0), 2.0 * 0.25 * 0.25, 1e-15);
  EXPECT_DOUBLE_EQ(mu(MfType::kPimf, {1, 4, 5, 10}, 4.5), 1.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kPimf, {1, 4, 5, 10}, 2.5), 0.5);
  EXPECT_DOUBLE_EQ(mu(MfType::kPimf, {1, 4, 5, 10}, 7.5), 0.5);
  // MATLAB collapses smf/zmf to a step when a >= b.
  EXPECT_DOUBLE_EQ(mu(MfType::kSmf, {5, 5}, 4.9), 0.0);
  EXPECT_DOUBLE_EQ(mu(MfType::kSmf, {5, 5}, 5.0), 1.0);
}

TEST(Membership, ParameterChecksNameTheProblem) {
  EXPECT_EQ(check_mf_params(MfType::kGaussmf, {1.0, 2.0}, 1), "");
  EXPECT_NE(check_mf_params(MfType::kGaussmf, {1.0}, 1).find("needs 2 parameters [sigma c]"),
            std::string::npos);
  EXPECT_NE(check_mf_params(MfType::kGaussmf, {0.0, 2.0}, 1).find("sigma"), std::string::npos);
  EXPECT_NE(check_mf_params(MfType::kTrimf, {0, 5, 3}, 1).find("a <= b <= c"), std::string::npos);
  EXPECT_NE(check_mf_params(MfType::kTrapmf, {0, 5, 3, 6}, 1).find("a <= b <= c <= d"),
            std::string::npos);
  EXPECT_NE(check_mf_params(MfType::kTrimf, {0, NAN, 3}, 1).find("not a finite"),
            std::string::npos);
  EXPECT_EQ(check_mf_params(MfType::kLinear, {1, 2, 3}, 2), "");
  EXPECT_NE(check_mf_params(MfType::kLinear, {1, 2}, 2), "");
  EXPECT_EQ(mf_type_from_name("gbellmf"), MfType::kGbellmf);
  EXPECT_FALSE(mf_type_from_name("gaussian").has_value());
}

}  // namespace
}  // namespace rehab::fuzzy
