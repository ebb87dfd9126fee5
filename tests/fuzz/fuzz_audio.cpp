// The audio loading wrapper (libsndfile decode, mono mix, soxr resample) and the analysis of what
// it returns: finite samples, finite ordered LSFs, or an error naming the file.
#include <cmath>
#include <stdexcept>

#include "dsp/analysis.h"
#include "fuzz_common.h"
#include "io/files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& path = fuzz::write_input(data, size, ".wav");
  std::vector<float> x;
  try {
    x = speechface::io::read_audio(path, 16000);
  } catch (const std::exception& e) {
    FUZZ_CHECK(std::string(e.what()).find(path) != std::string::npos);
    return 0;
  }
  for (float v : x) FUZZ_CHECK(std::isfinite(v));
  if (x.size() > 2400) x.resize(2400);  // 150 ms: a few frames (fuzz_analysis covers the analysis itself)
  const auto f = speechface::dsp::analyze_signal(x, speechface::dsp::AnalysisConfig{});
  for (int64_t t = 0; t < f.n_frames; ++t) {
    const double* l = f.lsf(t);
    for (int k = 0; k < f.order; ++k) {
      FUZZ_CHECK(std::isfinite(l[k]) && l[k] > 0 && l[k] < M_PI);
      if (k) FUZZ_CHECK(l[k] > l[k - 1]);
    }
    FUZZ_CHECK(std::isfinite(f.energy_db[t]));
  }
  return 0;
}
