// Per-frame analysis on arbitrary sample buffers: the bytes are the samples themselves (NaN, Inf,
// denormals, huge values included). LSFs must be finite, in (0, pi), strictly ascending; energy
// finite; the weighter on them finite.
#include <cmath>
#include <cstring>

#include "dsp/analysis.h"
#include "fuzz_common.h"
#include "models/weighter.h"

namespace {
struct Setup {
  speechface::dsp::LsfAnalyzer an;
  speechface::models::Codebook cb;
  speechface::models::Weighter w;
  Setup() {
    an.prepare(speechface::dsp::AnalysisConfig{});
    cb.lsf_order = 20;
    cb.n_pcs = 3;
    for (int i = 0; i < 300; ++i) {  // ordered LSF codewords spread over the band
      for (int k = 0; k < 20; ++k) cb.lsf_rad.push_back(static_cast<float>(M_PI * (k + 1 + 0.3 * std::sin(i + k)) / 21.5));
      for (int k = 0; k < 3; ++k) cb.pcs.push_back(static_cast<float>(std::cos(i * (k + 1))));
      cb.segment_of.push_back(i / 5);
    }
    cb.build_search_layout();
    w.prepare(cb, {});
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Setup s;
  const int n = s.an.config().window_samples() + 1;
  std::vector<float> x(n, 0.0f);
  std::memcpy(x.data(), data, std::min(size, x.size() * sizeof(float)));
  std::vector<double> lsf(20), pcs(3);
  double e;
  s.an.analyze(x.data(), lsf.data(), &e);
  FUZZ_CHECK(std::isfinite(e));
  for (int k = 0; k < 20; ++k) {
    FUZZ_CHECK(std::isfinite(lsf[k]) && lsf[k] > 0 && lsf[k] < M_PI);
    if (k) FUZZ_CHECK(lsf[k] > lsf[k - 1]);
  }
  s.w.process(lsf.data(), nullptr, 0, pcs.data());
  for (double p : pcs) FUZZ_CHECK(std::isfinite(p));
  return 0;
}
