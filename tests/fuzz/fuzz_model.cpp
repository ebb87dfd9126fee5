// Model file loader: a model that loads is usable (one weighter frame, finite PCs); anything else
// is an error naming the file. Truncations and flipped bytes are the corpus's bread and butter.
#include <cmath>
#include <stdexcept>

#include "fuzz_common.h"
#include "models/model.h"
#include "models/weighter.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& path = fuzz::write_input(data, size, ".sfm");
  speechface::models::Model m;
  try {
    m = speechface::models::load_model(path);
  } catch (const std::exception& e) {
    FUZZ_CHECK(std::string(e.what()).find(path) != std::string::npos);
    return 0;
  }
  speechface::models::Weighter w;
  w.prepare(m.codebook, {});
  std::vector<double> lsf(m.codebook.lsf_order), pcs(m.codebook.n_pcs);
  for (int k = 0; k < m.codebook.lsf_order; ++k) lsf[k] = M_PI * (k + 1) / (m.codebook.lsf_order + 1);
  w.process(lsf.data(), nullptr, 0, pcs.data());
  for (double p : pcs) FUZZ_CHECK(std::isfinite(p));
  return 0;
}
