// The codebook's search layout (Codebook, model.h): codewords in k-d order, in blocks of 8 or 16 with
// their boxes and 8-bit cells, as the full pass and the bounded search read them.
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "cell_bound.h"
#include "dsp/simd.h"
#include "kernels.h"

namespace speechface::models {

using namespace detail;

int Codebook::preferred_block() {
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__)
  // Blocks of 16 fill an AVX-512 register (worth their looser boxes, which start Eq. 5 on more
  // blocks). Without AVX-512 a block of 16 is two registers, which GCC lowers badly, so 8; and
  // without VNNI (the first AVX-512 CPUs) its cell bound has no SIMD kernel, so 8 there too.
  if (simd::x86_64_v4() && has_simd_cell_kernel(16)) return 16;
#endif
  return 8;
}

std::vector<int32_t> Codebook::kd_order() const {
  if (lsf_order < 1 || lsf_order > dsp::kMaxLpcOrder)  // a frame's arrays hold kMaxLpcOrder + 1 dimensions
    throw std::invalid_argument("codebook: " + std::to_string(lsf_order) + " LSFs, not 1 to " +
                                std::to_string(dsp::kMaxLpcOrder));
  const int64_t n = n_codewords();
  const int D = search_dims();
  auto value = [&](int64_t i, int k) { return k < lsf_order ? lsf_rad[i * lsf_order + k] : energy[i]; };
  // Spread is weighed by typical Eq. 5 weights: the codewords' own (they are frames of speech), the
  // energy dimension at beta 0.25.
  std::vector<double> typical(D, 0.0), lsf(lsf_order), h(lsf_order);
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < lsf_order; ++k) lsf[k] = lsf_rad[i * lsf_order + k];
    dsp::lsf_weights(lsf.data(), lsf_order, h.data());
    double h_mean = 0.0;
    for (int k = 0; k < lsf_order; ++k) {
      typical[k] += h[k];
      h_mean += h[k] / lsf_order;
    }
    if (D > lsf_order) typical[lsf_order] += 0.25 * h_mean;
  }
  std::vector<int32_t> order(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) order[i] = static_cast<int32_t>(i);
  // Halve [lo, hi) (lo a multiple of 16) at a multiple of 16 positions, or of 8 once it holds 16 or
  // fewer, down to eight, across the principal axis of its codewords in the weighted space (value_k
  // typical_k): LSFs are strongly correlated, and halves across their main direction are compact in
  // every dimension, so that blocks hold fewer far codewords than halving one dimension gives (the
  // bounded search computes Eq. 5 for about 10 % fewer blocks). The axis: power iterations, from the
  // dimension of widest spread, on the covariance of a strided sample of the node. A value not finite
  // or beyond kMaxAbsCoord (a corrupt codeword) takes no part and orders its codeword last. Ties
  // broken by index: deterministic (a plain build: no fused arithmetic to differ between CPUs).
  constexpr double kMaxAbsCoord = 1.0e3;
  constexpr int kPowerSteps = 16, kDims = dsp::kMaxLpcOrder + 1;
  constexpr int64_t kAxisSample = 256;
  std::vector<double> x(static_cast<size_t>(n) * D);
  std::vector<uint8_t> sane(static_cast<size_t>(n), 1);
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < D; ++k) {
      const double v = value(i, k);
      const bool ok = std::isfinite(v) && std::fabs(v) <= kMaxAbsCoord;
      x[static_cast<size_t>(i * D + k)] = ok ? v * typical[k] : 0.0;
      sane[static_cast<size_t>(i)] &= ok;
    }
  std::vector<double> key(static_cast<size_t>(n));
  std::vector<std::pair<int64_t, int64_t>> todo{{0, n}};
  while (!todo.empty()) {
    const auto [lo, hi] = todo.back();
    todo.pop_back();
    if (hi - lo <= 8) continue;
    const int64_t unit = hi - lo > 16 ? 16 : 8;
    const int64_t stride = std::max<int64_t>(1, (hi - lo) / kAxisSample);
    double mean[kDims] = {}, cov[kDims * kDims] = {};
    int64_t count = 0;
    for (int64_t p = lo; p < hi; p += stride) {
      const int32_t i = order[p];
      if (!sane[i]) continue;
      ++count;
      for (int k = 0; k < D; ++k) mean[k] += x[static_cast<size_t>(i) * D + k];
    }
    for (int k = 0; k < D; ++k) mean[k] = count ? mean[k] / count : 0.0;
    for (int64_t p = lo; p < hi; p += stride) {
      const int32_t i = order[p];
      if (!sane[i]) continue;
      double c[kDims];
      for (int k = 0; k < D; ++k) c[k] = x[static_cast<size_t>(i) * D + k] - mean[k];
      for (int k = 0; k < D; ++k)
        for (int l = 0; l <= k; ++l) cov[k * kDims + l] += c[k] * c[l];
    }
    for (int k = 0; k < D; ++k)
      for (int l = 0; l < k; ++l) cov[l * kDims + k] = cov[k * kDims + l];
    double axis[kDims] = {};
    int widest = 0;
    for (int k = 1; k < D; ++k) widest = cov[k * kDims + k] > cov[widest * kDims + widest] ? k : widest;
    axis[widest] = 1.0;
    for (int step = 0; step < kPowerSteps; ++step) {  // axis <- C axis, normalised
      double next[kDims] = {}, norm = 0.0;
      for (int k = 0; k < D; ++k) {
        for (int l = 0; l < D; ++l) next[k] += cov[k * kDims + l] * axis[l];
        norm += next[k] * next[k];
      }
      if (!(norm > 0.0) || !std::isfinite(norm)) break;  // all alike: keep the axis
      norm = std::sqrt(norm);
      for (int k = 0; k < D; ++k) axis[k] = next[k] / norm;
    }
    for (int64_t p = lo; p < hi; ++p) {
      const int32_t i = order[p];
      double dot = 0.0;
      for (int k = 0; k < D; ++k) dot += x[static_cast<size_t>(i) * D + k] * axis[k];
      key[static_cast<size_t>(i)] = sane[i] ? dot : std::numeric_limits<double>::infinity();
    }
    const int64_t mid = lo + ((hi - lo + unit - 1) / unit / 2) * unit;
    std::nth_element(order.begin() + lo, order.begin() + mid, order.begin() + hi,
                     [&](int32_t a, int32_t b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    todo.push_back({lo, mid});
    todo.push_back({mid, hi});
  }
  return order;
}

void Codebook::build_search_layout(const std::vector<int32_t>& order, int block_codewords) {
  if (block_codewords == 0) block_codewords = preferred_block();
  if (block_codewords != 8 && block_codewords != 16)
    throw std::invalid_argument("codebook: search blocks of 8 or 16 codewords, not " + std::to_string(block_codewords));
  if (lsf_order < 1 || lsf_order > dsp::kMaxLpcOrder)  // a frame's arrays hold kMaxLpcOrder + 1 dimensions
    throw std::invalid_argument("codebook: " + std::to_string(lsf_order) + " LSFs, not 1 to " +
                                std::to_string(dsp::kMaxLpcOrder));
  const int64_t n = n_codewords();
  if (static_cast<int64_t>(order.size()) != n)
    throw std::invalid_argument("codebook: a search order of " + std::to_string(order.size()) + " codewords for " +
                                std::to_string(n));
  std::vector<uint8_t> seen(static_cast<size_t>(n), 0);
  for (int32_t i : order) {
    if (i < 0 || i >= n || seen[static_cast<size_t>(i)])
      throw std::invalid_argument("codebook: the search order is not a permutation of the codewords (entry " +
                                  std::to_string(i) + ")");
    seen[static_cast<size_t>(i)] = 1;
  }
  block = block_codewords;
  const int B = block;
  const int64_t nb = n_blocks(), ng = n_groups();
  const int D = search_dims();
  const int64_t n_supers = (ng + B - 1) / B;
  auto value = [&](int64_t i, int k) { return k < lsf_order ? lsf_rad[i * lsf_order + k] : energy[i]; };
  search_order.assign(static_cast<size_t>(nb * B), -1);
  std::copy(order.begin(), order.end(), search_order.begin());
  search_pos.assign(static_cast<size_t>(n), 0);
  for (int64_t p = 0; p < n; ++p) search_pos[search_order[p]] = static_cast<int32_t>(p);

  lsf_blocked.assign(static_cast<size_t>(nb * B * D), kPadLsfRad);
  group_lo.assign(static_cast<size_t>(n_supers * D * B), kPadLsfRad);
  group_hi.assign(group_lo.size(), kPadLsfRad);
  for (int64_t b = 0; b < nb; ++b) {
    const int64_t g = b / B, jb = b % B;
    for (int k = 0; k < D; ++k) {
      float lo = FLT_MAX, hi = -FLT_MAX;
      for (int64_t p = b * B; p < std::min(n, (b + 1) * B); ++p) {
        const float v = value(search_order[p], k);
        lsf_blocked[static_cast<size_t>((b * D + k) * B + p % B)] = v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      float& glo = group_lo[static_cast<size_t>(((g / B) * D + k) * B + g % B)];
      float& ghi = group_hi[static_cast<size_t>(((g / B) * D + k) * B + g % B)];
      glo = jb == 0 ? lo : std::min(glo, lo);
      ghi = jb == 0 ? hi : std::max(ghi, hi);
    }
  }
  build_cell_codes(*this);
}

}  // namespace speechface::models
