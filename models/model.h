// speechface models: the trained audio-visual model (PCA of face points, 5L-codeword codebook,
// visual phoneme similarity matrix) and its file format.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "dsp/analysis.h"

namespace speechface::models {

inline constexpr int kContext = 3;             // neighbours each side in a context-phone (paper: 3)
inline constexpr int kCodewordsPerSegment = 5;  // "5 uniformly spaced locations in time"
inline constexpr int kNoPhone = -1;             // context position before/after the utterance

// Context-phone l3 l2 l1 c r1 r2 r3 as phone ids (index into Model::phones), kNoPhone at the edges.
using ContextPhone = std::array<int32_t, 2 * kContext + 1>;

// PCA of the point coordinates (Karhunen-Loeve, the paper's section 2.1).
struct Pca {
  int n_dims = 0, n_components = 0;
  std::vector<double> mean;         // n_dims: mean pose (after per-utterance normalisation: 0-mean deviations + pooled mean)
  std::vector<double> basis;        // n_dims x n_components, column k = k-th eigenvector (row-major)
  std::vector<double> eigenvalues;  // n_components
  double explained_variance = 0.0;  // fraction of total variance the kept components hold
  // pcs[n_components] -> points[n_dims]
  void reconstruct(const double* pcs, double* points) const noexcept;
  void project(const double* points, double* pcs) const noexcept;
};

// Codebook: L context segments x 5 codewords, each an LSF vector paired with a PC vector.
struct Codebook {
  int lsf_order = 0, n_pcs = 0;
  std::vector<float> lsf_rad;  // n_codewords x lsf_order (row-major)
  std::vector<float> pcs;      // n_codewords x n_pcs
  std::vector<int32_t> segment_of;  // n_codewords: index into segments' context list
  // Eq. 5's energy term (beyond the paper): each codeword's e_c = (E - E_max) / 10, E its frame's LPC
  // energy (dB) and E_max its training utterance's loudest; empty in models without it (format 1).
  std::vector<float> energy;
  // Eq. 5's per-LSF weights a_k (beyond the paper: d_i = sum_k a_k h_k |w_k - L_ik| + beta mean_k(h_k)
  // |e_t - e_i|), one per LSF, and the beta fitted with them; empty and < 0: none (a = 1, the
  // caller's beta). A property of the model (format 4); weighter.h's effective_config applies beta.
  std::vector<float> lsf_weight;
  double fitted_energy_weight = -1.0;
  bool has_lsf_weights() const { return !lsf_weight.empty(); }
  int64_t n_codewords() const { return lsf_order ? static_cast<int64_t>(lsf_rad.size()) / lsf_order : 0; }
  bool has_energy() const { return !energy.empty(); }
  // Dimensions of the search layout: the LSFs, then e_c when the codebook has energy.
  int search_dims() const { return lsf_order + (has_energy() ? 1 : 0); }

  // Derived search layout (built by build_search_layout(), which load_model and train call; model
  // files from format 3 store its k-d order, the costly part). Shared read-only by every weighter of
  // this model.
  // - The codewords in search order: a k-d order (kd_order()), so that neighbouring codewords are
  //   alike. search_order[pos] = codeword, search_pos[codeword] = pos; positions n_codewords() and up
  //   are padding.
  // - lsf_blocked: the LSFs (and e_c as one more dimension) transposed in blocks of block positions so
  //   that one SIMD lane holds one codeword, lsf_blocked[(b * D + k) * block + j] = L_{order[b * block
  //   + j], k} with D = search_dims() and L_{i, lsf_order} = e_i. Padding lanes hold kPadLsfRad, far
  //   from any frame.
  // - Bounding boxes for the bounded search of each group of block blocks (group_lo / group_hi,
  //   transposed in runs of `block` groups, [((g / block) * D + k) * block + g % block]). Padding
  //   groups' boxes hold kPadLsfRad.
  // - The bounded search's cells (weighter/cell_bound.h): per dimension the origin and width of 256 cells, and
  //   each codeword's cells and each block's lowest and highest, one byte per dimension.
  // Codewords per block (one SIMD value): 16 where the CPU has AVX-512, else 8 (preferred_block()).
  // The results do not depend on it: distances are summed the same way per codeword, and selections
  // are by (distance, index).
  int block = 8;
  static int preferred_block();
  static constexpr float kPadLsfRad = 1.0e4f;
  std::vector<int32_t> search_order, search_pos;
  std::vector<float> lsf_blocked;
  std::vector<float> group_lo, group_hi;
  std::vector<double> cell_origin, cell_width, cell_inv_width;
  std::vector<uint8_t> cell_codes, cell_box_lo, cell_box_hi;
  int cell_quads() const { return (search_dims() + 3) / 4; }  // four dimensions to a 32-bit lane
  // The k-d order: a permutation of the codewords, by recursive halving at multiples of 16 positions
  // across the principal axis of the node's codewords, and last each 16's halves (so that blocks of 8
  // and of 16 both take it). Deterministic. It never changes a selection; past 256 candidates (and with the
  // whole codebook) the softmax sums them in search order, so there the order is in the last bits.
  std::vector<int32_t> kd_order() const;
  // The layout from a k-d order (kd_order(), or the one a model file stored). block_codewords 0:
  // preferred_block(); else 8 or 16. Throws std::invalid_argument, naming it, when `order` is not a
  // permutation of the codewords.
  void build_search_layout(const std::vector<int32_t>& order, int block_codewords = 0);
  void build_search_layout(int block_codewords = 0) { build_search_layout(kd_order(), block_codewords); }
  int64_t n_blocks() const { return (n_codewords() + block - 1) / block; }
  int block_shift() const { return block == 16 ? 4 : 3; }  // log2(block)
  int64_t n_groups() const { return (n_blocks() + block - 1) / block; }
  bool has_search_layout() const {
    return lsf_order > 0 && lsf_blocked.size() == static_cast<size_t>(n_blocks() * block * search_dims()) &&
           search_order.size() == static_cast<size_t>(n_blocks() * block) &&
           group_lo.size() == static_cast<size_t>((n_groups() + block - 1) / block * search_dims() * block) &&
           cell_codes.size() == static_cast<size_t>(n_blocks() * cell_quads() * block * 4);
  }
};

struct TrainInfo {
  std::string normalisation;  // "utterance" | "none"
  std::string segmentation;   // "labels" | "fixed-N" (automatic)
  int64_t n_utterances = 0, n_frames = 0;
};

struct Model {
  // 2: + the energy term (codebook energy, energy_ref_db). Version 1 files load without it.
  // 3: + the codewords' k-d order (Codebook::kd_order()), so that load skips computing it. Versions
  // 1 and 2 compute it at load.
  // 4: + Eq. 5's per-LSF weights and their beta (Codebook::lsf_weight, fitted_energy_weight; empty
  // and -1 when not fitted). Versions 1 to 3 load with a = 1 and the caller's beta.
  static constexpr uint32_t kVersion = 4;
  uint32_t file_version = kVersion;    // the version it was read from (not stored)
  dsp::AnalysisConfig analysis;
  std::vector<std::string> point_columns;  // e.g. UL_x, UL_y, UL_z, ...
  Pca pca;
  Codebook codebook;
  std::vector<ContextPhone> contexts;  // one per segment (empty when trained without labels)
  std::vector<std::string> phones;     // phone inventory (empty without labels)
  std::vector<double> similarity;      // phones x phones, Eq. 3
  double nu = 10.0;                    // Eq. 3
  TrainInfo info;
  // Live E_ref floor P: the mean over training utterances of their loudest frame's LPC energy (dB).
  double energy_ref_db = 0.0;
  // Not stored: the model the low-latency preset runs instead (engine::resolve_preset), analysed
  // with a 20 ms window; the built-in's twin, or one a caller attached. It must outlive this model.
  const Model* low_latency_twin = nullptr;
  bool has_labels() const { return !phones.empty(); }
};

// The model file's bytes (magic, version, payload, CRC-32); io::save_model writes them atomically.
std::string serialize_model(const Model& model);
// Throws std::runtime_error naming the path (or name) and what is wrong (magic, version, truncation,
// checksum).
Model load_model(const std::string& path);
Model parse_model(const char* bytes, size_t n_bytes, const std::string& name);
// "" or a note for the user about how this model runs (a version 1 file: without the energy term).
std::string model_note(const Model& model, const std::string& name);
// The built-in model (STEM-E2VA pooled, models/builtin/), embedded in the library: no file needed.
// low_latency: its twin, trained alike with a 20 ms analysis window instead of 30 (5 ms sooner; the
// low-latency preset's model, docs/ACCURACY.md section 6).
const Model& builtin_model(bool low_latency = false);

}  // namespace speechface::models
