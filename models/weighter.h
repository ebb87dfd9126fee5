// speechface models: the codebook weighter (Arslan & Talkin Eq. 5-8).
//
// Per frame: Eq. 5 perceptually weighted distance of the incoming LSF vector w to every codeword
// LSF vector L_i, plus (beyond the paper, in models that carry it) an energy term:
//   d_i = sum_k h_k |w_k - L_ik| + beta * mean_k(h_k) * |e_t - e_i|,
// e = (E - E_ref) / 10 with E the LPC frame's energy in dB (E_ref: the utterance's loudest frame
// offline, max(P, loudest so far) live; e_i from the codeword's training utterance); Eq. 6 softmax
// weights v_i(gamma); gamma chosen from the grid gamma_min..gamma_max
// (step gamma_step) minimising Eq. 5's distance between w and its reconstruction w^ (Eq. 7);
// Eq. 8 PCs p^ = sum v_i F_i with that gamma.
//
// Design: the Eq. 5 pass runs over the codewords (all 5L when text-free) on a blocked layout, one
// codeword per SIMD lane, and is the only part whose cost grows with the codebook. Up to 256
// candidates it is bounded (exact; WeighterConfig::bounded_search): a best-first search that keeps
// the max_candidates nearest so far (in a heap up to 64, beyond in a buffer cut to them a few times a
// frame), starting from the blocks of the previous frame's nearest, and
// never computes Eq. 5 for a block whose group's bounding box, or whose 8-bit cell bound
// (weighter/cell_bound.h: of its box, then of each codeword) lies beyond the max_candidates-th of them. The softmax of
// Eq. 6-8 then runs on the max_candidates nearest codewords (default 20), selected exactly: the
// same set (by distance, then index) a full sort would give. Beyond them the weights are small at the
// gammas Eq. 7 picks on speech: with the energy term, 20 scored higher on the dev sets than 256 or
// the whole codebook (docs/ACCURACY.md, scripts/reproduce/accuracy.sh).
// max_candidates = 0 runs the softmax over the whole codebook, pruned only by the exact bound:
// codewords with gamma * (d_i - d_min) > prune_nats weigh less than e^-prune_nats of the best one
// (40 nats: < 1e-12 relative for a million codewords).
// process() is real-time safe after prepare(): noexcept, no allocation, no locks. Its output depends
// only on its inputs (the bounded search's state from the previous call changes the work, never
// the result).
//
// Where it lives (models/weighter/): reference.cpp (the equations, plainly: read it first),
// selection.cpp (the k nearest from distance keys), distances.h/.cpp (Eq. 5 per ISA),
// bounded_search.cpp, cell_bound.cpp, softmax.cpp (Eq. 6-8), weighter.cpp (this class), batch.cpp
// (WeighterBatch), layout.cpp (the codebook's search layout, declared in model.h).
#pragma once

#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "model.h"

namespace speechface::models {

struct WeighterConfig {
  double gamma_min = 0.2, gamma_max = 2.0, gamma_step = 0.2;  // Eq. 6-7 search grid
  double prune_nats = 40.0;  // exact pruning bound (see above); <= 0 disables it
  int max_candidates = 20;   // > 0: softmax over this many nearest codewords (20: docs/ACCURACY.md); 0 = the whole codebook
  // Exact speed-up of the text-free search when max_candidates (up to 256) selects: Eq. 5 only in the
  // blocks of the k-d ordered codebook whose bounds could hold a codeword within the
  // max_candidates-th nearest found so far (starting from the previous frame's nearest). Same
  // candidates, same output; false: every distance in full (distances() then holds them all).
  bool bounded_search = true;
  double energy_weight = 0.25;  // beta of the energy term (0: the paper's Eq. 5; 0.25: docs/ACCURACY.md); needs codebook energy
  // A model's fitted beta (Codebook::fitted_energy_weight) replaces energy_weight; false: energy_weight
  // wins (`--energy-weight` given).
  bool model_energy_weight = true;
};

// The settings a weighter of this codebook runs with: config, with the model's fitted beta when it
// has one and config lets it. (Its a_k need nothing here: they fold into h_k.)
WeighterConfig effective_config(const Codebook& codebook, const WeighterConfig& config);

struct WeighterResult {
  double gamma = 0.0;         // chosen gamma (Eq. 7)
  double lsf_error = 0.0;     // Eq. 5 distance between w and w^ at that gamma
  double min_distance = 0.0;  // Eq. 5 distance to the nearest codeword
  int64_t n_candidates = 0;   // codewords in the softmax
};

class Weighter;

// The weighter's per-frame working memory: written and read within one process() call, and large
// (most of a live stream's memory: distances, selection keys, softmax chunks). Weighters run one after
// another on one thread can share one, so that a pool worker's streams find it in that core's
// cache instead of each bringing its own from DRAM on every frame (a live pool of hundreds of
// streams). fit() allocates (not real-time). Used by one thread at a time; it must outlive every
// Weighter sharing it.
class WeighterScratch {
 public:
  void fit(const Codebook& codebook, const WeighterConfig& config);  // grow to serve this pair too
  bool fits(const Codebook& codebook, const WeighterConfig& config) const;

 private:
  friend class Weighter;
  template <class Scratch, class F>
  static void for_each(Scratch& s, const Codebook& codebook, const WeighterConfig& config, F f);
  std::vector<float> distance;       // n_codewords (padded to the block size), search order
  std::vector<int32_t> cand;         // candidate codeword indices
  std::vector<double> cand_d;        // their distances - d_min
  std::vector<double> chunk_v;       // their Eq. 6 numerators per gamma (gammas x chunk)
  std::vector<double> g_lsf_sum, g_wsum;  // per gamma: sum v_i L_i (x order), sum v_i
  std::vector<std::pair<float, int32_t>> heap;  // nearest (distance, index) of a subset search
  std::vector<float> block_min;      // per eight positions (a block of 8, half one of 16): smallest distance
  std::vector<uint64_t> keys;        // (distance bits << 32 | index): collected for the final selection, or the bounded search's heap
  std::vector<int32_t> sel;          // blocks whose minimum is within the selection threshold
  std::vector<uint64_t> edge;        // keys of the bin holding the k-th (scratch, bounded)
  std::vector<uint32_t> hist;        // selection histogram (1024 bins from d_min)
  std::vector<int32_t> probe;        // the bounded search: the blocks it searches first
  std::vector<uint8_t> probe_mark;   // a bit per block: listed (cleared before process() returns)
  std::vector<float> group_lb;       // the bounded search: each group's box bound
  std::vector<int32_t> group_order;  // the groups it searches, nearest first (and a bucketing scratch)
  std::vector<uint64_t> rank_bits;   // K > 64: a bit per codeword, the selection's (sorting it by codeword)
  std::vector<uint32_t> rank_base;   // and the bits set before each word
};

class Weighter {
 public:
  Weighter() = default;
  Weighter(const Weighter&) = delete;  // s_ may point at its own scratch
  Weighter& operator=(const Weighter&) = delete;
  // Share `scratch` (fitted to this weighter's codebook and config) instead of its own, which is
  // freed; false (and nothing changes) if it does not fit. Not real-time (frees). After it,
  // candidates() and distances() hold only until any Weighter sharing it processes a frame.
  // nullptr: back to its own (allocates).
  bool share_scratch(WeighterScratch* scratch);
  void fit_scratch(WeighterScratch& scratch) const;  // grow `scratch` to serve this weighter too
  // The codebook must outlive the weighter; its search layout is used if built, else copied here.
  void prepare(const Codebook& codebook, const WeighterConfig& config);
  // Real-time safe. in: lsf[0..order-1] (rad); energy_norm: the frame's e_t (NaN, or a codebook
  // without energy: no energy term); subset: codeword indices to search, or nullptr for all 5L
  // (text-free). out: pcs[0..n_pcs-1] (Eq. 8). Never NaN for finite ordered input.
  WeighterResult process(const double* lsf_rad, double energy_norm, const int32_t* subset, int64_t n_subset,
                         double* pcs) noexcept;
  // Without the energy term.
  WeighterResult process(const double* lsf_rad, const int32_t* subset, int64_t n_subset, double* pcs) noexcept {
    return process(lsf_rad, std::numeric_limits<double>::quiet_NaN(), subset, n_subset, pcs);
  }
  bool uses_energy() const;  // the codebook has energy and beta > 0
  const WeighterConfig& config() const { return config_; }
  // After process(): the codewords in the softmax (unordered) and every searched codeword's Eq. 5
  // distance (float, in search order: the subset's, or Codebook::search_order; with the bounded
  // search only the blocks searched in full are current). For tests and benchmarks.
  // After a WeighterBatch's shared pass, distances() is not current (the batch held them).
  const int32_t* candidates() const { return s_->cand.data(); }
  const float* distances() const { return s_->distance.data(); }
  // Its text-free frames run the full Eq. 5 pass (max_candidates 0 or over 256, bounded_search off, or
  // a codebook of at most max_candidates): the frames a WeighterBatch can weigh together. (Up to 256
  // the bounded search alone costs a live pool less than shared full passes: bench/RESULTS.md 4c.)
  bool full_pass() const noexcept;
  const Codebook* searched_codebook() const { return own_.lsf_order ? &own_ : codebook_; }

 private:
  friend class WeighterBatch;
  int query(const Codebook& cb, const double* lsf_rad, double energy_norm, float* wf, float* hf) noexcept;
  WeighterResult finish(const Codebook& cb, const double* lsf_rad, const int32_t* subset, int64_t n_search,
                        int64_t n_bounded, const float* distance, const float* block_min, WeighterResult res,
                        double* pcs) noexcept;
  // The k nearest of a subset search (one pass keeping a max-heap).
  int64_t select_nearest(const int32_t* subset, int64_t n_search, const float* distance, float d_min, int64_t k) noexcept;
  // The k nearest of the whole-codebook search (after the blocked pass over every block).
  int64_t select_nearest_blocked(int64_t n, const int32_t* order, const float* distance, const float* block_min,
                                 float d_min, int64_t k) noexcept;
  int64_t probe_blocks(const Codebook& cb) noexcept;  // the bounded search's first blocks
  void sort_codeword_keys(int64_t k) noexcept;        // s_->keys[0, k) in codeword order
  const Codebook* codebook_ = nullptr;
  Codebook own_;  // a copy with its search layout, when the caller's has none
  WeighterConfig config_;
  WeighterScratch own_scratch_;
  WeighterScratch* s_ = &own_scratch_;
  std::vector<double> gammas_;
  bool step_is_first_ = false;  // grid gamma_min * (1, 2, 3, ...): one exp per candidate
 public:
  int64_t collected_ = 0;  // pairs collected for the final selection (or offered to the bounded search's heap)
  int64_t searched_blocks_ = 0, kept_blocks_ = 0;  // blocks of the whole-codebook searches, and of them whose Eq. 5 pass began
 private:
  std::vector<int32_t> prev_;                // the previous frame's nearest (the bounded search)
  int64_t n_prev_ = 0;
  std::vector<double> h_, w_hat_;
};

// Frames of several weighters weighed together (a live pool's tick, one frame from each of many
// streams). Frames whose weighters search the same codebook with the full pass (full_pass()) share
// one pass over it, tile by tile: each tile of codewords is read once for all of them while it is in
// L1, instead of the whole codebook once per frame (it does not fit L2). Everything after Eq. 5 runs per
// frame with its own weighter's config. Every other frame is weighed alone by process(). Each frame's
// outputs are exactly process()'s (the same distances bit for bit, then the same code).
// Threads: one at a time. fit() allocates; add() and run() are real-time safe. The weighters, and
// each frame's lsf_rad and output arrays, must stay valid until run() returns.
class WeighterBatch {
 public:
  explicit WeighterBatch(int capacity = 8);
  void fit(const Codebook& codebook);  // room for its distances (not real-time)
  void fit(const Weighter& weighter) { if (weighter.searched_codebook()) fit(*weighter.searched_codebook()); }
  int capacity() const { return capacity_; }
  int size() const { return n_; }
  bool full() const { return n_ == capacity_; }
  // Queues a frame (the arguments of Weighter::process, text-free); its outputs are written by run().
  // false (nothing queued) when the batch is full: run() first.
  bool add(Weighter* weighter, const double* lsf_rad, double energy_norm, double* pcs,
           WeighterResult* result = nullptr) noexcept;
  void run() noexcept;  // weighs every queued frame, then empties the batch
  int64_t shared_frames = 0, passes = 0;  // frames weighed in a shared pass, and those passes

 private:
  struct Item {
    Weighter* w;
    const double* lsf;
    double energy_norm;
    double* pcs;
    WeighterResult* result;
  };
  int capacity_;
  int n_ = 0;
  std::vector<Item> items_;
  std::vector<int> group_;
  std::vector<uint8_t> done_;
  size_t n_padded_ = 0, d_stride_ = 0, m_stride_ = 0;  // distances per slot; floats between slots
  std::vector<float> distance_, block_min_;  // capacity x n_padded_, capacity x n_padded_ / 8
  std::vector<float> query_;                 // capacity x 2 x (kMaxLpcOrder + 1): w and h as floats
};

// The energy term's units: e = (E - E_ref) / 10, E and E_ref in dB.
inline double energy_norm(double e_db, double ref_db) { return (e_db - ref_db) / 10.0; }
// Offline E_ref: an utterance's loudest LPC frame (dB); -100 dB (the floor) when it has none.
double loudest_db(const std::vector<double>& lpc_energy_db);

// A deliberately plain transcription of Eq. 5-8 in double precision: every codeword in
// `codewords` (all when null) in the softmax, exp() per codeword per gamma, no pruning, no layout.
// The reference the optimised weighter is tested and benchmarked against.
WeighterResult reference_weigh(const Codebook& codebook, const WeighterConfig& config, const double* lsf_rad,
                               const int32_t* codewords, int64_t n_codewords, double* pcs,
                               double energy_norm = std::numeric_limits<double>::quiet_NaN());

}  // namespace speechface::models
