#include "distances.h"

namespace speechface::models::detail {

SF_SIMD_CLONES
float all_distances8(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                     float* block_min) noexcept {
  return all_distances_impl<8>(blocked, n_blocks, order, w, h, d, block_min);
}
SF_SIMD_CLONES16
float all_distances16(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                      float* block_min) noexcept {
  return all_distances_impl<16>(blocked, n_blocks, order, w, h, d, block_min);
}

}  // namespace speechface::models::detail
