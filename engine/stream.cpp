#include "stream.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>


namespace speechface::engine {
namespace {
constexpr int64_t kMinRingSamples = 1 << 12;  // the ring's least size (0.26 s at 16 kHz)
constexpr size_t kClockEntries = 64;
}  // namespace

Stream::Stream(const models::Model& model, const StreamConfig& config, double input_rate_hz)
    : model_(model), config_(config), ac_(model.analysis), input_rate_hz_(input_rate_hz) {
  if (!(input_rate_hz > 0) || !std::isfinite(input_rate_hz))
    throw std::invalid_argument("stream: input rate " + std::to_string(input_rate_hz) + " Hz must be positive");
  if (model.pca.n_components > kMaxFramePcs || model.pca.n_dims > kMaxFrameDims)
    throw std::invalid_argument("model has " + std::to_string(model.pca.n_components) + " PCs and " +
                                std::to_string(model.pca.n_dims) + " point coordinates; a stream takes at most " +
                                std::to_string(kMaxFramePcs) + " and " + std::to_string(kMaxFrameDims));
  if (config.smoother != dsp::SmootherKind::kCausalTriangular && config.smoother != dsp::SmootherKind::kHeldTriangular)
    throw std::invalid_argument(std::string("stream: smoother ") + dsp::smoother_name(config.smoother) +
                                " is offline only; a stream takes causal-triangular or held-triangular");
  ratio_ = ac_.sample_rate_hz / input_rate_hz;
  if (input_rate_hz != ac_.sample_rate_hz)
    resampler_ = std::make_unique<StreamResampler>(input_rate_hz, ac_.sample_rate_hz, kMaxBlockFrames);
  analyzer_.prepare(ac_);
  weighter_.prepare(model.codebook, config.weighter);
  energy_ref_db_ = model.energy_ref_db;
  smoother_.prepare(model.pca.n_components, config.triangle_ms, ac_.frame_rate_hz,
                    config.smoother == dsp::SmootherKind::kHeldTriangular);
  window_buf_.resize(static_cast<size_t>(ac_.window_samples() + 1));
  lsf_.resize(ac_.lpc_order);
  pcs_.resize(model.pca.n_components);
  smoothed_.resize(model.pca.n_components);
  energy_ring_.assign(static_cast<size_t>(2 * smoother_.delay() + 2), -120.0);
  clock_time_.assign(kClockEntries, 0.0);
  clock_sample_.assign(kClockEntries, -1);
  // The ring holds what a frame's window reads: the window, one frame hop, and one block's samples
  // (a block's frames are analysed before the next block is taken), twice over and a power of two.
  // Small, so that hundreds of streams' rings stay in cache.
  const double need = ac_.window_samples() + 2.0 + ac_.sample_rate_hz / ac_.frame_rate_hz + std::ceil(kMaxBlockFrames * ratio_) + 64.0;
  int64_t ring = kMinRingSamples;
  while (ring < 2.0 * need) ring *= 2;
  ring_.assign(static_cast<size_t>(ring), 0.0f);
  ring_mask_ = ring - 1;
  const auto calibration = config.calibration ? *config.calibration : models::calibrate_controls(model);
  mapper_.prepare(calibration, config.controls, ac_.frame_rate_hz, config.speech_threshold_db);
  c_ll_ = calibration.points.ll_v;
  c_ul_ = calibration.points.ul_v;
  layout_ = make_frame_layout(model.point_columns, model.pca.n_components, calibration, config.controls);
  frame_.n_pcs = model.pca.n_components;
  frame_.n_dims = model.pca.n_dims;
  compute_s_ = config.known_compute_s >= 0 ? config.known_compute_s : measure_compute_s();
  next_frame_ = -1;
  advance_frame();
}

StreamPreset resolve_preset(const models::Model& model, StreamConfig config, bool low_latency,
                            const models::ControlCalibration* twin_calibration) {
  if (!low_latency) return {&model, config};
  config.smoother = dsp::SmootherKind::kHeldTriangular;
  if (!model.low_latency_twin) return {&model, config};
  config.calibration = twin_calibration;  // the caller's for the twin, else computed by the stream
  return {model.low_latency_twin, config};
}

void Stream::advance_frame() {
  ++next_frame_;
  next_end_ = ac_.window_start(next_frame_) + ac_.window_samples();
  next_centre_ = ac_.frame_centre(next_frame_);
}

double Stream::measure_compute_s() {
  // A representative frame (flat spectrum) through analysis + the whole-codebook weighter.
  std::vector<float> noise(window_buf_.size());
  uint32_t seed = 12345;
  for (float& v : noise) {
    seed = seed * 1664525u + 1013904223u;
    v = static_cast<float>(static_cast<int32_t>(seed) / 2147483648.0 * 0.1);
  }
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 5; ++i) {
    const double t0 = steady_now_s();
    double e, e_lpc;
    analyzer_.analyze(noise.data(), lsf_.data(), &e, &e_lpc);
    weighter_.process(lsf_.data(), models::energy_norm(e_lpc, energy_ref_db_), nullptr, 0, pcs_.data());
    best = std::min(best, steady_now_s() - t0);
  }
  return best;
}

LatencyBudget Stream::latency_budget(double device_buffer_s) const {
  LatencyBudget b;
  b.device_s = device_buffer_s;
  b.resampler_s = resampler_ ? resampler_->delay_s() : 0.0;
  b.half_window_s = 0.5 * ac_.window_samples() / ac_.sample_rate_hz;
  b.smoother_s = smoother_.delay() / ac_.frame_rate_hz;
  b.smoother_frames = smoother_.delay();
  b.compute_s = compute_s_;
  return b;
}

bool Stream::push(const float* samples, size_t n, double capture_time_s, int64_t clock_frame) noexcept {
  if (in_n_ > 0 || input_done_ || (!samples && n)) return false;
  in_ = samples;
  in_n_ = n;
  in_capture_time_s_ = capture_time_s;
  in_clock_ = clock_frame >= 0 ? clock_frame : n_input_ + static_cast<int64_t>(n) - 1;
  n_input_ += static_cast<int64_t>(n);
  return true;
}

size_t Stream::copy_input_16k(int64_t from, float* out, size_t max) const {
  from = std::max(from, n_samples_ - static_cast<int64_t>(ring_.size()));
  size_t k = 0;
  for (int64_t i = std::max<int64_t>(from, 0); i < n_samples_ && k < max; ++i) out[k++] = ring_[static_cast<size_t>(i & ring_mask_)];
  return k;
}

double Stream::capture_time_of(int64_t sample) const {
  const size_t last = (clock_pos_ + kClockEntries - 1) % kClockEntries;
  if (clock_sample_[last] < 0) return 0.0;
  return clock_time_[last] - static_cast<double>(clock_sample_[last] - sample) / ac_.sample_rate_hz;
}

void Stream::append_samples(const float* x, size_t n, double capture_time_s, int64_t clock_sample) {
  // Into the ring in at most two runs (the second from its start); n is at most the ring (blocks are
  // far shorter), so only the last ring's worth of x matters either way.
  const size_t ring = ring_.size(), keep = std::min(n, ring);
  const size_t at = static_cast<size_t>((n_samples_ + static_cast<int64_t>(n - keep)) & ring_mask_);
  const size_t first = std::min(keep, ring - at);
  std::copy(x + (n - keep), x + (n - keep) + first, ring_.data() + at);
  std::copy(x + (n - keep) + first, x + n, ring_.data());
  n_samples_ += static_cast<int64_t>(n);
  clock_time_[clock_pos_] = capture_time_s;
  clock_sample_[clock_pos_] = clock_sample;
  clock_pos_ = (clock_pos_ + 1) % kClockEntries;
}

void Stream::emit_pose(const double* pcs, int64_t pose) {
  frame_.index = pose;
  frame_.pose_time_s = pose / ac_.frame_rate_hz;
  frame_.pose_capture_time_s = capture_time_of(std::min(ac_.frame_centre(pose), n_samples_ - 1));
  frame_.energy_db = energy_ring_[static_cast<size_t>(pose) % energy_ring_.size()];
  frame_.speech = frame_.energy_db > config_.speech_threshold_db;
  for (int k = 0; k < frame_.n_pcs; ++k) frame_.pcs[k] = pcs[k];
  model_.pca.reconstruct(pcs, frame_.points);
  frame_.aperture_mm = (c_ll_ >= 0 && c_ul_ >= 0) ? frame_.points[c_ul_] - frame_.points[c_ll_]
                                                   : std::numeric_limits<double>::quiet_NaN();
  frame_.has_controls = config_.controls.enabled;
  if (frame_.has_controls) mapper_.map(frame_.points, frame_.energy_db, frame_.controls);
  pending_ = true;
}

// Real-time: fixed buffers only. A frame's analysis up to the weighter: the window, LSFs (into lsf_) and
// energy; returns the energy term's e_t.
double Stream::begin_frame(int64_t m) {
  const int n_win = ac_.window_samples();
  const int64_t start = ac_.window_start(m) - 1;  // one extra sample for pre-emphasis
  // Samples [start, start + n_win] from the ring, zeros before the first and past the last: the
  // valid run copied in at most two pieces (where it wraps).
  float* out = window_buf_.data();
  const int64_t lo = std::clamp<int64_t>(-start, 0, n_win + 1), hi = std::clamp<int64_t>(n_samples_ - start, lo, n_win + 1);
  std::fill(out, out + lo, 0.0f);
  const int64_t ring = static_cast<int64_t>(ring_.size());
  for (int64_t i = lo; i < hi;) {
    const int64_t at = (start + i) & ring_mask_, run = std::min(hi - i, ring - at);
    std::copy(ring_.data() + at, ring_.data() + at + run, out + i);
    i += run;
  }
  std::fill(out + hi, out + n_win + 1, 0.0f);
  double energy, lpc_energy;
  analyzer_.analyze(window_buf_.data(), lsf_.data(), &energy, &lpc_energy);
  energy_ring_[static_cast<size_t>(m) % energy_ring_.size()] = energy;
  // The energy term's E_ref live: max(P, the loudest frame so far); offline it is the utterance's
  // loudest (the only difference between the two).
  energy_ref_db_ = std::max(energy_ref_db_, lpc_energy);
  frame_.capture_time_s = capture_time_of(std::min(start + n_win, n_samples_ - 1));
  frame_.ready_time_s = clock_time_[(clock_pos_ + kClockEntries - 1) % kClockEntries];
  return models::energy_norm(lpc_energy, energy_ref_db_);
}

// After the weighter (PCs in pcs_): the smoother, the pose it completes, the frame's counters.
void Stream::end_frame(int64_t m, double compute_s) {
  if (smoother_.push(pcs_.data(), smoothed_.data())) emit_pose(smoothed_.data(), m - smoother_.delay());
  compute_max_s_ = std::max(compute_max_s_, compute_s);
  compute_sum_s_ += compute_s;
  ++frames_analysed_;
}

void Stream::analyse_frame(int64_t m) {
  const RtSection rt(config_.rt_probe);
  const double t0 = steady_now_s();
  const double e = begin_frame(m);
  weighter_.process(lsf_.data(), e, nullptr, 0, pcs_.data());  // Eq. 5-8 over all 5L
  end_frame(m, steady_now_s() - t0);
  advance_frame();
}

bool Stream::frame_ready() const {
  if (phase_ == Phase::kFinalFrames) return next_centre_ <= n_samples_ - 1;  // the offline frame count
  return next_end_ <= n_samples_;                                            // its look-ahead is here
}

// Real-time: the next block of the push (at most what the resampler takes at once) resampled and
// re-blocked into the ring, with fixed buffers only.
void Stream::take_block() {
  const RtSection rt(config_.rt_probe);
  const size_t n = std::min<size_t>(in_n_, kMaxBlockFrames);
  if (resampler_) {
    const size_t k = resampler_->process(in_, n);
    append_samples(resampler_->out(), k, in_capture_time_s_, static_cast<int64_t>(std::llround(static_cast<double>(in_clock_) * ratio_)));
  } else {
    append_samples(in_, n, in_capture_time_s_, in_clock_);
  }
  in_ += n;
  in_n_ -= n;
}

// End of input: the resampler's tail; then the last frames (zero padding as offline) and the
// smoother's flush, one frame at a time as next() asks.
void Stream::begin_final() {
  if (resampler_) {
    const size_t n = resampler_->drain();
    append_samples(resampler_->out(), n, clock_time_[(clock_pos_ + kClockEntries - 1) % kClockEntries], n_samples_ + static_cast<int64_t>(n) - 1);
  }
  phase_ = Phase::kFinalFrames;
}

const FaceFrame* Stream::hand_out() {
  pending_ = false;
  frame_.emit_time_s = steady_now_s();
  ++frames_out_;
  return &frame_;
}

bool Stream::next(FaceFrame* out) {
  const FaceFrame* f = next();
  if (!f) return false;
  // The fields and the valid PCs, points and controls: not the arrays' unused tails.
  out->index = f->index;
  out->pose_time_s = f->pose_time_s;
  out->capture_time_s = f->capture_time_s;
  out->pose_capture_time_s = f->pose_capture_time_s;
  out->emit_time_s = f->emit_time_s;
  out->ready_time_s = f->ready_time_s;
  out->speech = f->speech;
  out->energy_db = f->energy_db;
  out->aperture_mm = f->aperture_mm;
  out->n_pcs = f->n_pcs;
  out->n_dims = f->n_dims;
  std::copy_n(f->pcs, f->n_pcs, out->pcs);
  std::copy_n(f->points, f->n_dims, out->points);
  out->has_controls = f->has_controls;
  std::copy_n(f->controls, models::kNumControls, out->controls);
  return true;
}

const FaceFrame* Stream::next_slow() {
  for (;;) {
    if (pending_) return hand_out();
    switch (phase_) {
      case Phase::kRunning:
        if (frame_ready()) analyse_frame(next_frame_);
        else if (in_n_ > 0) take_block();
        else if (input_done_) begin_final();
        else return nullptr;  // the look-ahead is not here yet
        break;
      case Phase::kFinalFrames:
        if (frame_ready()) {
          analyse_frame(next_frame_);
        } else {
          flush_pose_ = std::max<int64_t>(next_frame_ - smoother_.delay(), 0);
          phase_ = Phase::kFlushing;
        }
        break;
      case Phase::kFlushing:
        if (smoother_.flush(smoothed_.data())) emit_pose(smoothed_.data(), flush_pose_++);
        else phase_ = Phase::kDone;
        break;
      case Phase::kDone:
        return nullptr;
    }
  }
}

StreamStats Stream::stats() const {
  StreamStats s;
  s.frames_out = frames_out_;
  s.samples_in = n_samples_;
  s.frames_analysed = frames_analysed_;
  s.compute_max_ms = 1000.0 * compute_max_s_;
  s.compute_mean_ms = frames_analysed_ ? 1000.0 * compute_sum_s_ / static_cast<double>(frames_analysed_) : 0.0;
  return s;
}

}  // namespace speechface::engine
