#include "model.h"

namespace speechface::models {

void Pca::reconstruct(const double* pc, double* points) const noexcept {
  for (int d = 0; d < n_dims; ++d) {
    double v = mean[d];
    const double* row = &basis[static_cast<size_t>(d) * n_components];
    for (int k = 0; k < n_components; ++k) v += row[k] * pc[k];
    points[d] = v;
  }
}

void Pca::project(const double* points, double* pc) const noexcept {
  for (int k = 0; k < n_components; ++k) pc[k] = 0.0;
  for (int d = 0; d < n_dims; ++d) {
    const double x = points[d] - mean[d];
    const double* row = &basis[static_cast<size_t>(d) * n_components];
    for (int k = 0; k < n_components; ++k) pc[k] += row[k] * x;
  }
}

}  // namespace speechface::models
