#include "rehab/dsp/features.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace rehab::dsp {
namespace {

struct Names {
  Feature feature;
  const char* name;
};
constexpr Names kNames[] = {
    {Feature::kRms, "rms"},       {Feature::kMav, "mav"}, {Feature::kIemg, "iemg"},
    {Feature::kSsi, "ssi"},       {Feature::kVar, "var"}, {Feature::kWl, "wl"},
    {Feature::kVOrder, "vorder"}, {Feature::kLog, "log"}, {Feature::kLog1p, "log1p"},
};

}  // namespace

const char* to_string(Feature feature) {
  for (const Names& n : kNames) {
    if (n.feature == feature) return n.name;
  }
  return "unknown";
}

std::optional<Feature> parse_feature(std::string_view name) {
  for (const Names& n : kNames) {
    if (name == n.name) return n.feature;
  }
  return std::nullopt;
}

std::vector<Feature> parse_feature_list(std::string_view list) {
  std::vector<Feature> out;
  std::size_t pos = 0;
  while (true) {
    const std::size_t comma = list.find(',', pos);
    const std::string_view item =
        list.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    const std::optional<Feature> f = parse_feature(item);
    if (!f) {
      throw std::invalid_argument("unknown feature '" + std::string(item) +
                                  "' (known: rms,mav,iemg,ssi,var,wl,vorder,log,log1p)");
    }
    if (std::find(out.begin(), out.end(), *f) != out.end()) {
      throw std::invalid_argument("feature '" + std::string(item) + "' listed twice");
    }
    out.push_back(*f);
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  return out;
}

std::vector<Feature> all_features() {
  std::vector<Feature> out;
  for (const Names& n : kNames) out.push_back(n.feature);
  return out;
}

void validate(const FeatureParams& params) {
  if (!(params.v_order > 0.0) || !std::isfinite(params.v_order)) {
    throw std::invalid_argument("v-order exponent must be a finite number > 0, got " +
                                std::to_string(params.v_order));
  }
  if (!(params.log_floor > 0.0) || !std::isfinite(params.log_floor)) {
    throw std::invalid_argument("LOG zero guard (log_floor) must be a finite number > 0");
  }
}

namespace {

struct Needs {
  bool sq = false, abs = false, wl = false, vpow = false, log = false, log1p = false;
};

Needs needs_of(const std::vector<Feature>& features) {
  Needs n;
  for (Feature f : features) {
    switch (f) {
      case Feature::kRms:
      case Feature::kSsi:
      case Feature::kVar:
        n.sq = true;
        break;
      case Feature::kMav:
      case Feature::kIemg:
        n.abs = true;
        break;
      case Feature::kWl:
        n.wl = true;
        break;
      case Feature::kVOrder:
        n.vpow = true;
        break;
      case Feature::kLog:
        n.log = true;
        break;
      case Feature::kLog1p:
        n.log1p = true;
        break;
    }
  }
  return n;
}

inline double vpow_of(double a, double v) {
  return v == 2.0 ? a * a : (v == 1.0 ? a : std::pow(a, v));
}
inline double log_of(double a, double floor) { return std::log(a < floor ? floor : a); }
inline double log1p_of(double a) { return std::log(1.0 + a); }  // see the header on why not log1p

struct Sums {
  double sq = 0.0, abs = 0.0, wl = 0.0, vpow = 0.0, log = 0.0, log1p = 0.0;
};

// Sums over one window, in sample order.
Sums window_sums(const double* x, std::size_t n, std::size_t stride, const Needs& need,
                 const FeatureParams& params) {
  Sums s;
  for (std::size_t i = 0; i < n; ++i) {
    const double v = x[i * stride];
    const double a = std::fabs(v);
    if (need.sq) s.sq += v * v;
    if (need.abs) s.abs += a;
    if (need.wl && i > 0) s.wl += std::fabs(v - x[(i - 1) * stride]);
    if (need.vpow) s.vpow += vpow_of(a, params.v_order);
    if (need.log) s.log += log_of(a, params.log_floor);
    if (need.log1p) s.log1p += log1p_of(a);
  }
  return s;
}

void finish(const Sums& s, std::size_t n, const std::vector<Feature>& features,
            const FeatureParams& params, double* out, std::size_t out_stride) {
  const double nd = static_cast<double>(n);
  const double v = params.v_order;
  for (std::size_t k = 0; k < features.size(); ++k) {
    double value = 0.0;
    switch (features[k]) {
      case Feature::kRms:
        value = std::sqrt(s.sq / nd);
        break;
      case Feature::kMav:
        value = s.abs / nd;
        break;
      case Feature::kIemg:
        value = s.abs;
        break;
      case Feature::kSsi:
        value = s.sq;
        break;
      case Feature::kVar:
        value = s.sq / (nd - 1.0);
        break;
      case Feature::kWl:
        value = s.wl;
        break;
      case Feature::kVOrder:
        value = v == 2.0 ? std::sqrt(s.vpow / nd) : std::pow(s.vpow / nd, 1.0 / v);
        break;
      case Feature::kLog:
        value = std::exp(s.log / nd);
        break;
      case Feature::kLog1p:
        value = std::exp(s.log1p / nd);
        break;
    }
    out[k * out_stride] = value;
  }
}

}  // namespace

void compute_features(const double* x, std::size_t n, std::size_t stride,
                      const std::vector<Feature>& features, const FeatureParams& params,
                      double* out) noexcept {
  const Needs need = needs_of(features);
  finish(window_sums(x, n, stride, need, params), n, features, params, out, 1);
}

FeatureExtractor::FeatureExtractor(FeatureExtractorConfig config) : config_(std::move(config)) {
  if (config_.channels < 1 || config_.channels > kMaxChannels) {
    throw std::invalid_argument("features: channels must be 1.." + std::to_string(kMaxChannels) +
                                ", got " + std::to_string(config_.channels));
  }
  if (config_.window < 2) {
    throw std::invalid_argument("features: window must be at least 2 samples, got " +
                                std::to_string(config_.window));
  }
  if (config_.hop < 1) throw std::invalid_argument("features: hop must be at least 1 sample");
  if (config_.features.empty()) throw std::invalid_argument("features: no feature selected");
  validate(config_.params);
  const Needs need = needs_of(config_.features);
  need_sq_ = need.sq;
  need_abs_ = need.abs;
  need_wl_ = need.wl;
  need_vpow_ = need.vpow;
  need_log_ = need.log;
  need_log1p_ = need.log1p;
  block_len_ = std::gcd(config_.window, config_.hop);
  blocks_per_window_ = config_.window / block_len_;
  const std::size_t nc = static_cast<std::size_t>(config_.channels);
  blocks_.assign(blocks_per_window_ * nc, BlockSums{});
  current_.assign(nc, BlockSums{});
  previous_.assign(nc, 0.0);
  values_.assign(config_.features.size() * nc, 0.0);
  window_.channels = config_.channels;
  window_.features = &config_.features;
  window_.values = values_.data();
}

void FeatureExtractor::reset() noexcept {
  std::fill(blocks_.begin(), blocks_.end(), BlockSums{});
  std::fill(current_.begin(), current_.end(), BlockSums{});
  std::fill(previous_.begin(), previous_.end(), 0.0);
  slot_ = 0;
  in_block_ = 0;
  seen_ = 0;
}

bool FeatureExtractor::add_frame(const double* frame) noexcept {
  const std::size_t nc = static_cast<std::size_t>(config_.channels);
  const FeatureParams& p = config_.params;
  const bool first_in_block = in_block_ == 0;
  for (std::size_t c = 0; c < nc; ++c) {
    BlockSums& b = current_[c];
    const double x = frame[c];
    const double a = std::fabs(x);
    if (need_sq_) b.sq += x * x;
    if (need_abs_) b.abs += a;
    if (need_wl_ && seen_ > 0) {
      const double d = std::fabs(x - previous_[c]);
      if (first_in_block) {
        b.lead = d;
      } else {
        b.wl_inner += d;
      }
    }
    if (need_vpow_) b.vpow += vpow_of(a, p.v_order);
    if (need_log_) b.log += log_of(a, p.log_floor);
    if (need_log1p_) b.log1p += log1p_of(a);
    previous_[c] = x;
  }
  ++seen_;
  if (++in_block_ < block_len_) return false;

  // Block complete: into the ring, start the next one.
  for (std::size_t c = 0; c < nc; ++c) {
    blocks_[slot_ * nc + c] = current_[c];
    current_[c] = BlockSums{};
  }
  slot_ = slot_ + 1 == blocks_per_window_ ? 0 : slot_ + 1;
  in_block_ = 0;
  const std::size_t n = config_.window;
  if (seen_ < n || (seen_ - n) % config_.hop != 0) return false;

  // The window is the last blocks_per_window_ blocks, oldest at slot_.
  for (std::size_t c = 0; c < nc; ++c) {
    Sums s;
    std::size_t slot = slot_;
    for (std::size_t k = 0; k < blocks_per_window_; ++k) {
      const BlockSums& b = blocks_[slot * nc + c];
      s.sq += b.sq;
      s.abs += b.abs;
      s.wl += k == 0 ? b.wl_inner : b.lead + b.wl_inner;
      s.vpow += b.vpow;
      s.log += b.log;
      s.log1p += b.log1p;
      slot = slot + 1 == blocks_per_window_ ? 0 : slot + 1;
    }
    finish(s, n, config_.features, p, values_.data() + c, nc);
  }
  window_.start_sample = seen_ - n;
  // Refreshed here rather than once so a copied or moved extractor points at its own data.
  window_.channels = config_.channels;
  window_.features = &config_.features;
  window_.values = values_.data();
  return true;
}

}  // namespace rehab::dsp
