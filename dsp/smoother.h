// speechface dsp: smoothing of PC trajectories (the paper's section 2.3: "a triangular averaging
// window over a 100 ms duration", or spline interpolation).
//
// Trajectories are row-major n_frames x dim arrays at the frame rate. The centred triangle and the
// causal (delayed) triangle give the same poses: the causal one emits pose (m - delay) after input
// frame m, and both renormalise the weights over the frames that exist at the signal's ends.
// The held triangle emits one frame sooner: the triangle's newest tap, not yet analysed, is filled
// by holding the newest estimate (100 ms at 60 Hz: weights 1:2:3:3 over m-3..m for pose m-1). One
// 30 ms frame says where the lips are, not where they are heading, so the last frame of look-ahead
// is kept and the one before it dropped.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace speechface::dsp {

enum class SmootherKind { kNone, kTriangular, kCausalTriangular, kHeldTriangular, kSpline };

// Parses "none" | "triangular" | "causal-triangular" | "held-triangular" | "spline"; throws
// std::invalid_argument.
SmootherKind parse_smoother(const std::string& name);
const char* smoother_name(SmootherKind kind);

// Triangle weights w_j = 1 - |j| / (half + 1)... over j = -half..half, where the triangle spans
// window_ms in total: half = floor(window_ms/2 * frame_rate / 1000 - eps) frames with nonzero weight.
// 100 ms at 60 Hz: half = 2, weights 1/3, 2/3, 1, 2/3, 1/3 (unnormalised).
std::vector<double> triangle_weights(double window_ms, double frame_rate_hz);
// Frames of delay of the causal triangle (= half).
int triangle_delay_frames(double window_ms, double frame_rate_hz);

// Offline smoothing, in place. dim values per frame.
void smooth_triangular(std::vector<double>& traj, int dim, double window_ms, double frame_rate_hz);
// Least-squares cubic B-spline with uniform knots every knot_spacing_ms (offline only).
void smooth_spline(std::vector<double>& traj, int dim, double knot_spacing_ms, double frame_rate_hz);

// Streaming causal triangle: push one frame, get the smoothed pose `delay()` frames back.
// Real-time safe after prepare() (ring buffer sized there). held: the held triangle (one frame less
// delay, the newest tap holding the newest frame; at the end of input too).
class CausalTriangular {
 public:
  void prepare(int dim, double window_ms, double frame_rate_hz, bool held = false);
  void reset() noexcept;
  int delay() const { return half_ - held_; }
  // Push input frame m; returns true and writes pose (m - delay) into out when it exists (m >= delay).
  bool push(const double* in, double* out) noexcept;
  // At end of input: writes the next pending pose (renormalised over the frames that exist).
  // Returns false when no pose is pending.
  bool flush(double* out) noexcept;

 private:
  void emit(int64_t pose, double* out) const noexcept;
  int dim_ = 0, half_ = 0, held_ = 0;  // held_: future taps filled by the newest frame
  std::vector<double> weights_;  // 2*half+1
  std::vector<double> ring_;     // (2*half+1) x dim
  int64_t n_in_ = 0;             // frames pushed
  int64_t next_pose_ = 0;        // next pose to emit
};

}  // namespace speechface::dsp
