// What the JavaScript side (js/src/core.js) needs beyond the C API: where each field of the C API's
// structs sits in wasm memory, so that it reads frames without guessing a compiler's layout.
#include <cstddef>
#include <cstdint>

#include "models/weighter/cell_bound.h"
#include "speechface/speechface.h"

namespace {
#define SF_FIELD(T, f) static_cast<int32_t>(offsetof(T, f))
constexpr int32_t kLayout[] = {
    // speechface_frame: size, then the offset of each field in declaration order
    static_cast<int32_t>(sizeof(speechface_frame)), SF_FIELD(speechface_frame, index),
    SF_FIELD(speechface_frame, pose_time_s), SF_FIELD(speechface_frame, capture_time_s),
    SF_FIELD(speechface_frame, emit_time_s), SF_FIELD(speechface_frame, speech), SF_FIELD(speechface_frame, energy_db),
    SF_FIELD(speechface_frame, aperture_mm), SF_FIELD(speechface_frame, n_pcs), SF_FIELD(speechface_frame, n_coords),
    SF_FIELD(speechface_frame, pcs), SF_FIELD(speechface_frame, points), SF_FIELD(speechface_frame, has_controls),
    SF_FIELD(speechface_frame, controls),
    // speechface_options
    static_cast<int32_t>(sizeof(speechface_options)), SF_FIELD(speechface_options, max_candidates),
    SF_FIELD(speechface_options, smoother_ms), SF_FIELD(speechface_options, controls),
    SF_FIELD(speechface_options, speech_threshold_db), SF_FIELD(speechface_options, queue_blocks),
    SF_FIELD(speechface_options, low_latency),
    // speechface_stats
    static_cast<int32_t>(sizeof(speechface_stats)), SF_FIELD(speechface_stats, frames_out),
    SF_FIELD(speechface_stats, audio_blocks_dropped), SF_FIELD(speechface_stats, samples_analysed),
    SF_FIELD(speechface_stats, compute_mean_ms), SF_FIELD(speechface_stats, compute_max_ms),
    SF_FIELD(speechface_stats, latency_p50_ms), SF_FIELD(speechface_stats, latency_p99_ms),
    // the arrays' lengths
    SPEECHFACE_MAX_PCS, SPEECHFACE_MAX_POINT_COORDS, SPEECHFACE_NUM_CONTROLS};
#undef SF_FIELD
}  // namespace

// The table above, in that order (js/src/core.js names them); returns its length.
extern "C" SPEECHFACE_API int32_t speechface_wasm_layout(const int32_t** table) {
  *table = kLayout;
  return static_cast<int32_t>(sizeof kLayout / sizeof kLayout[0]);
}

// The weigher's cell-bound kernel: its name ("simd128" in this build) and, for the test that holds the
// SIMD128 kernel to the plain one (tests/wasm/test_node.mjs: the same frames bit for bit), a switch
// to the plain kernel. Not part of the C API.
extern "C" SPEECHFACE_API const char* speechface_wasm_cell_kernel(void) { return speechface::models::cell_kernel(8); }
extern "C" SPEECHFACE_API void speechface_wasm_force_plain_kernels(int32_t plain) {
  speechface::models::force_plain_cell_kernel(plain != 0);
}
