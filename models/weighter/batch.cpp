// WeighterBatch (weighter.h): several frames' Eq. 5 in one pass over a shared codebook, tile by tile.
#include "cell_bound.h"
#include "distances.h"
#include "dsp/analysis.h"
#include "kernels.h"

namespace speechface::models {

using namespace detail;

namespace {
constexpr size_t kQueryFloats = 2 * (dsp::kMaxLpcOrder + 1);  // a frame's w and h, as floats
constexpr int64_t kPassTileBytes = 24 * 1024;  // a tile of the shared pass: in L1 beside the distances it writes
constexpr int kMaxBatch = 64;
}  // namespace

WeighterBatch::WeighterBatch(int capacity)
    : capacity_(std::clamp(capacity, 1, kMaxBatch)), items_(static_cast<size_t>(capacity_)), group_(static_cast<size_t>(capacity_)),
      done_(static_cast<size_t>(capacity_)), query_(static_cast<size_t>(capacity_) * kQueryFloats) {}

void WeighterBatch::fit(const Codebook& codebook) {
  const size_t n_padded = static_cast<size_t>((codebook.n_codewords() + 15) / 16 * 16);  // either block size
  if (n_padded <= n_padded_) return;
  n_padded_ = n_padded;
  // Slots a few cache lines more apart than a power of two: the frames' writes at one tile then
  // fall in different L1 sets.
  d_stride_ = n_padded_ + 16 * 5;
  m_stride_ = n_padded_ / 8 + 16 * 3;
  distance_.assign(static_cast<size_t>(capacity_) * d_stride_, 0.0f);
  block_min_.assign(static_cast<size_t>(capacity_) * m_stride_, 0.0f);
}

bool WeighterBatch::add(Weighter* weighter, const double* lsf_rad, double energy_norm, double* pcs,
                        WeighterResult* result) noexcept {
  if (n_ == capacity_) return false;
  items_[static_cast<size_t>(n_++)] = Item{weighter, lsf_rad, energy_norm, pcs, result};
  return true;
}

void WeighterBatch::run() noexcept {
  auto alone = [](const Item& it) {
    const WeighterResult r = it.w->process(it.lsf, it.energy_norm, nullptr, 0, it.pcs);
    if (it.result) *it.result = r;
  };
  std::fill_n(done_.begin(), n_, uint8_t{0});
  for (int i = 0; i < n_; ++i) {
    if (done_[static_cast<size_t>(i)]) continue;
    const Item& first = items_[static_cast<size_t>(i)];
    const Codebook* cb = first.w->searched_codebook();
    // The frames that can share this one's pass: the same codebook searched in full, and room here.
    int n_group = 0;
    if (cb && first.w->full_pass() && static_cast<size_t>(cb->n_blocks() * cb->block) <= n_padded_)
      for (int j = i; j < n_; ++j) {
        const Item& it = items_[static_cast<size_t>(j)];
        if (!done_[static_cast<size_t>(j)] && it.w->searched_codebook() == cb && it.w->full_pass()) {
          group_[static_cast<size_t>(n_group++)] = j;
          done_[static_cast<size_t>(j)] = 1;
        }
      }
    if (n_group < 2) {
      alone(first);
      done_[static_cast<size_t>(i)] = 1;
      continue;
    }
    const int kB = cb->block, D = cb->search_dims();
    const int64_t n_blocks = cb->n_blocks();
    float d_min[kMaxBatch];
    for (int g = 0; g < n_group; ++g) {
      const Item& it = items_[static_cast<size_t>(group_[static_cast<size_t>(g)])];
      float* q = &query_[static_cast<size_t>(g) * kQueryFloats];
      it.w->query(*cb, it.lsf, it.energy_norm, q, q + kQueryFloats / 2);
      d_min[g] = FLT_MAX;
    }
    // Eq. 5 tile by tile: each tile's codewords for every frame of the group (the same terms in the
    // same order as process()'s pass: the same bits).
    const int64_t tile = std::max<int64_t>(4, kPassTileBytes / (int64_t{4} * kB * D) / 4 * 4);
    for (int64_t t0 = 0; t0 < n_blocks; t0 += tile) {
      const int64_t nb = std::min(tile, n_blocks - t0);
      const float* p = cb->lsf_blocked.data() + t0 * D * kB;
      for (int g = 0; g < n_group; ++g) {
        const float* q = &query_[static_cast<size_t>(g) * kQueryFloats];
        float* d = &distance_[static_cast<size_t>(g) * d_stride_ + static_cast<size_t>(t0 * kB)];
        float* bm = &block_min_[static_cast<size_t>(g) * m_stride_ + static_cast<size_t>(t0 * kB / 8)];
        const float m = kB == 16 ? all_distances16(p, nb, D, q, q + kQueryFloats / 2, d, bm)
                                 : all_distances8(p, nb, D, q, q + kQueryFloats / 2, d, bm);
        d_min[g] = std::min(d_min[g], m);
      }
    }
    for (int g = 0; g < n_group; ++g) {
      const Item& it = items_[static_cast<size_t>(group_[static_cast<size_t>(g)])];
      Weighter& w = *it.w;
      for (int k = 0; k < cb->n_pcs; ++k) it.pcs[k] = 0.0;
      w.searched_blocks_ += n_blocks;
      w.kept_blocks_ += n_blocks;
      WeighterResult res;
      res.min_distance = d_min[g];
      res = w.finish(*cb, it.lsf, nullptr, cb->n_codewords(), -1, &distance_[static_cast<size_t>(g) * d_stride_],
                     &block_min_[static_cast<size_t>(g) * m_stride_], res, it.pcs);
      if (it.result) *it.result = res;
    }
    shared_frames += n_group;
    ++passes;
  }
  n_ = 0;
}

}  // namespace speechface::models
