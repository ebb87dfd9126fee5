#include "live.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace speechface::engine {
namespace {
constexpr int64_t kMinRingSamples = 1 << 12;  // the ring's least size (0.26 s at 16 kHz)
constexpr size_t kClockEntries = 64;
// Latency histograms: 0.1 ms bins up to 100 ms, then 2 ms bins up to 2 s (the last bin: beyond).
// 8 KB each, not 80: three per stream, hundreds of streams.
constexpr double kFineBinMs = 0.1, kFineMs = 100.0, kCoarseBinMs = 2.0, kMaxBinnedMs = 2000.0;
constexpr size_t kFineBins = 1000;
constexpr size_t kLatencyBins = kFineBins + 950;  // the index of the last bin (beyond 2 s)
size_t latency_bin(double ms) {
  if (!(ms > 0.0)) return 0;
  if (ms < kFineMs) return std::min(kFineBins - 1, static_cast<size_t>(ms / kFineBinMs));
  if (ms >= kMaxBinnedMs) return kLatencyBins;
  return std::min(kLatencyBins - 1, kFineBins + static_cast<size_t>((ms - kFineMs) / kCoarseBinMs));
}
double bin_centre_ms(size_t i) {
  return i < kFineBins ? (i + 0.5) * kFineBinMs : kFineMs + (static_cast<double>(i - kFineBins) + 0.5) * kCoarseBinMs;
}
constexpr auto kIdleSleep = std::chrono::microseconds(500);
constexpr double kIdleSleepS = 0.0005;
constexpr double kMaxIdleSleepS = 0.02;     // bounds how late end of input is noticed
constexpr double kArrivalMarginPeriods = 0.25;  // wake this much of a callback period early (jitter),
constexpr double kMaxArrivalMarginS = 0.001;    // at most 1 ms

LatencyStats summarise(const std::vector<uint64_t>& hist, double max_ms) {
  LatencyStats l;
  for (uint64_t c : hist) l.n += c;
  if (!l.n) return l;
  auto pct = [&](double q) {
    const uint64_t target = static_cast<uint64_t>(std::ceil(q * l.n));
    uint64_t acc = 0;
    for (size_t i = 0; i < hist.size(); ++i) {
      acc += hist[i];
      if (acc >= target) return i < kLatencyBins ? bin_centre_ms(i) : max_ms;
    }
    return max_ms;
  };
  l.p50_ms = pct(0.5);
  l.p99_ms = pct(0.99);
  l.max_ms = max_ms;
  return l;
}

std::vector<uint64_t> snapshot(const std::atomic<uint32_t>* hist) {
  std::vector<uint64_t> h(kLatencyBins + 1);
  for (size_t i = 0; i <= kLatencyBins; ++i) h[i] = hist[i].load(std::memory_order_relaxed);
  return h;
}

void record(std::atomic<uint32_t>* hist, std::atomic<double>& max_ms, double ms) {
  if (ms > max_ms.load(std::memory_order_relaxed)) max_ms.store(ms, std::memory_order_relaxed);
  hist[latency_bin(ms)].fetch_add(1, std::memory_order_relaxed);
}

// Sleeps until wake_s (steady time), at most kMaxIdleSleepS; a 0.5 ms poll when wake_s has passed.
void idle_until(double wake_s) {
  const double wait_s = wake_s - steady_now_s();
  if (wait_s > kIdleSleepS)
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(wait_s, kMaxIdleSleepS)));
  else
    std::this_thread::sleep_for(kIdleSleep);
}
}  // namespace

LivePipeline::LivePipeline(const models::Model& model, const LiveConfig& config)
    : model_(model), config_(config), ac_(model.analysis), frames_(config.external_threads ? 1 : config.frame_queue_frames, 1, 0) {
  if (model.pca.n_components > kMaxFramePcs || model.pca.n_dims > kMaxFrameDims)
    throw std::runtime_error("model has " + std::to_string(model.pca.n_components) + " PCs and " +
                             std::to_string(model.pca.n_dims) + " point coordinates; the live engine takes at most " +
                             std::to_string(kMaxFramePcs) + " and " + std::to_string(kMaxFrameDims));
  input_ = std::make_unique<BlockQueue>(config.audio_queue_blocks);
  frame_token_ = std::make_unique<moodycamel::ProducerToken>(frames_);
  analyzer_.prepare(ac_);
  weighter_.prepare(model.codebook, config.weighter);
  energy_ref_db_ = model.energy_ref_db;
  smoother_.prepare(model.pca.n_components, config.triangle_ms, ac_.frame_rate_hz);
  window_buf_.resize(static_cast<size_t>(ac_.window_samples() + 1));
  lsf_.resize(ac_.lpc_order);
  pcs_.resize(model.pca.n_components);
  smoothed_.resize(model.pca.n_components);
  energy_ring_.assign(static_cast<size_t>(2 * smoother_.delay() + 2), -120.0);
  clock_time_.assign(kClockEntries, 0.0);
  clock_sample_.assign(kClockEntries, -1);
  for (auto* h : {&latency_hist_, &newest_hist_, &service_hist_}) {
    h->reset(new std::atomic<uint32_t>[kLatencyBins + 1]);
    for (size_t i = 0; i <= kLatencyBins; ++i) (*h)[i].store(0, std::memory_order_relaxed);
  }
  const auto calibration = config.calibration ? *config.calibration
                                               : models::calibrate_controls(model, config.lower_lip, config.upper_lip);
  mapper_.prepare(calibration, config.controls, ac_.frame_rate_hz, config.speech_threshold_db);
  c_ll_ = calibration.points.ll_v;
  c_ul_ = calibration.points.ul_v;
  layout_ = make_frame_layout(model.point_columns, model.pca.n_components, calibration, config.controls);
  if (config.record_max_s > 0) record_.reserve(static_cast<size_t>(config.record_max_s * ac_.sample_rate_hz));
  frame_.n_pcs = model.pca.n_components;
  frame_.n_dims = model.pca.n_dims;
}

LivePipeline::~LivePipeline() {
  if (analysis_thread_.joinable() || sink_thread_.joinable() || (config_.external_threads && started_ && !pooled_)) finish();
}

double LivePipeline::half_window_s() const { return 0.5 * ac_.window_samples() / ac_.sample_rate_hz; }
double LivePipeline::smoother_delay_s() const { return smoother_.delay() / ac_.frame_rate_hz; }

double LivePipeline::measure_compute_s() {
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

void LivePipeline::start(double source_rate_hz, FrameSink* sink) {
  if (!(source_rate_hz > 0)) throw std::invalid_argument("live: source rate must be positive");
  source_rate_hz_ = source_rate_hz;
  ratio_ = ac_.sample_rate_hz / source_rate_hz;
  if (source_rate_hz != ac_.sample_rate_hz)
    resampler_ = std::make_unique<StreamResampler>(source_rate_hz, ac_.sample_rate_hz, kMaxBlockFrames);
  // The ring holds what a frame's window reads: the window, one frame hop, and one block's samples
  // (each block's frames are analysed as it arrives), twice over and a power of two. Small, so that
  // hundreds of pooled streams' rings stay in cache.
  const double need = ac_.window_samples() + 2.0 + ac_.sample_rate_hz / ac_.frame_rate_hz + std::ceil(kMaxBlockFrames * ratio_) + 64.0;
  int64_t ring = kMinRingSamples;
  while (ring < 2.0 * need) ring *= 2;
  ring_.assign(static_cast<size_t>(ring), 0.0f);
  ring_mask_ = ring - 1;
  sink_ = sink;
  sink_->begin(layout_);
  started_ = true;
  if (config_.external_threads) return;
  analysis_thread_ = std::thread([this] { analysis_loop(); });
  sink_thread_ = std::thread([this] { sink_loop(); });
}

void LivePipeline::finish() {
  input_done_ = true;
  if (analysis_thread_.joinable()) analysis_thread_.join();
  if (sink_thread_.joinable()) sink_thread_.join();
  if (config_.external_threads && started_ && !pooled_)  // nobody else services it: do it here
    while (!done()) service();
}

void LivePipeline::stop() {
  stop_requested_ = true;
  finish();
}

double LivePipeline::capture_time_of(int64_t sample) const {
  const size_t last = (clock_pos_ + kClockEntries - 1) % kClockEntries;
  if (clock_sample_[last] < 0) return 0.0;
  return clock_time_[last] - static_cast<double>(clock_sample_[last] - sample) / ac_.sample_rate_hz;
}

void LivePipeline::append_samples(const float* x, size_t n, double capture_time_s, int64_t clock_sample) {
  // Into the ring in at most two runs (the second from its start); n is at most the ring (the caller's
  // blocks are far shorter), so only the last ring's worth of x matters either way.
  const size_t ring = ring_.size(), keep = std::min(n, ring);
  const size_t at = static_cast<size_t>((n_samples_ + static_cast<int64_t>(n - keep)) & ring_mask_);
  const size_t first = std::min(keep, ring - at);
  std::copy(x + (n - keep), x + (n - keep) + first, ring_.data() + at);
  std::copy(x + (n - keep) + first, x + n, ring_.data());
  if (config_.record_max_s > 0)
    for (size_t i = 0; i < n && record_.size() < record_.capacity(); ++i) record_.push_back(x[i]);
  n_samples_ += static_cast<int64_t>(n);
  samples_published_.store(n_samples_, std::memory_order_relaxed);
  clock_time_[clock_pos_] = capture_time_s;
  clock_sample_[clock_pos_] = clock_sample;
  clock_pos_ = (clock_pos_ + 1) % kClockEntries;
}

void LivePipeline::emit_pose(const double* pcs, int64_t pose) {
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
  if (config_.external_threads) {  // this thread is the sink's too: straight to it, no queue between
    deliver(frame_);
    return;
  }
  if (config_.lossless) {
    while (!frames_.try_enqueue(*frame_token_, frame_)) std::this_thread::sleep_for(kIdleSleep);  // the sink thread makes room
  } else if (!frames_.try_enqueue(*frame_token_, frame_)) {
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  frames_ready_.signal();  // a futex wake only if the sink sleeps; never waits
}

// Real-time: fixed buffers only. A frame's analysis up to the weighter: the window, LSFs (into lsf_) and
// energy; returns the energy term's e_t.
double LivePipeline::begin_frame(int64_t m) {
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
void LivePipeline::end_frame(int64_t m, double compute_s) {
  if (smoother_.push(pcs_.data(), smoothed_.data())) emit_pose(smoothed_.data(), m - smoother_.delay());
  if (compute_s > compute_max_s_.load(std::memory_order_relaxed)) compute_max_s_.store(compute_s, std::memory_order_relaxed);
  compute_sum_s_.store(compute_sum_s_.load(std::memory_order_relaxed) + compute_s, std::memory_order_relaxed);
  frames_analysed_.fetch_add(1, std::memory_order_relaxed);
}

void LivePipeline::analyse_frame(int64_t m) {
  const RtSection rt;
  const double t0 = steady_now_s();
  const double e = begin_frame(m);
  weighter_.process(lsf_.data(), e, nullptr, 0, pcs_.data());  // Eq. 5-8 over all 5L
  end_frame(m, steady_now_s() - t0);
}

// A pool's batched weighing: the frame up to the weighter now, queued in the worker's batch; the pool
// runs the batch and calls complete_staged().
void LivePipeline::stage_frame(int64_t m) {
  const RtSection rt;
  const double t0 = steady_now_s();
  const double e = begin_frame(m);
  if (!batch_->batch.add(&weighter_, lsf_.data(), e, pcs_.data()) || batch_->n_staged == batch_->staged.size()) {
    weighter_.process(lsf_.data(), e, nullptr, 0, pcs_.data());  // no room (the pool keeps some): alone
    end_frame(m, steady_now_s() - t0);
    ++next_frame_;
    return;
  }
  batch_->staged[batch_->n_staged++] = this;
  staged_ = true;
  staged_compute_s_ = steady_now_s() - t0;
}

void LivePipeline::complete_staged(double batch_share_s) {
  {
    const RtSection rt;
    const double t0 = steady_now_s();
    staged_ = false;
    end_frame(next_frame_, staged_compute_s_ + batch_share_s + (steady_now_s() - t0));
    ++next_frame_;
  }
  analyse_ready_frames(false);  // the samples may hold the next frame already: staged in turn
}

void PoolBatch::fit(const models::Codebook& codebook) {
  batch.fit(codebook);
  staged.resize(static_cast<size_t>(batch.capacity()));
  done.resize(staged.size());
}

bool PoolBatch::run() {
  bool any = false;
  while (batch.size() > 0) {
    any = true;
    const double t0 = steady_now_s();
    const int n = batch.size();
    batch.run();
    const double share_s = (steady_now_s() - t0) / n;
    const size_t n_done = n_staged;
    std::copy_n(staged.begin(), n_done, done.begin());
    n_staged = 0;
    for (size_t i = 0; i < n_done; ++i) done[i]->complete_staged(share_s);  // may stage their next frames
  }
  return any;
}

void LivePipeline::analyse_ready_frames(bool final) {
  const int n_win = ac_.window_samples();
  for (;;) {
    const int64_t m = next_frame_;
    if (final) {
      if (ac_.frame_centre(m) > n_samples_ - 1) break;  // the offline frame count
    } else if (ac_.window_start(m) + n_win - 1 >= n_samples_) {
      break;  // look-ahead not yet here
    }
    if (batch_ && !final) {  // to the pool's batch; next_frame_ advances when it completes
      stage_frame(m);
      if (staged_) return;
      continue;
    }
    analyse_frame(m);
    ++next_frame_;
  }
}

// Real-time: resampling, re-blocking and the frames it completes use fixed buffers only.
void LivePipeline::handle_block(const AudioBlock& b) {
  const RtSection rt;
  if (b.clock_frame != last_clock_frame_) {  // the first block of a new callback
    if (last_clock_frame_ >= 0) {
      callback_frames_ = b.clock_frame - last_clock_frame_;
      paced_ = b.capture_time_s - last_arrival_s_ >= 0.9 * static_cast<double>(callback_frames_) / source_rate_hz_;
    }
    last_clock_frame_ = b.clock_frame;
    last_arrival_s_ = b.capture_time_s;
  }
  if (resampler_) {
    const size_t n = resampler_->process(b.samples, b.n);
    append_samples(resampler_->out(), n, b.capture_time_s, static_cast<int64_t>(std::llround(b.clock_frame * ratio_)));
  } else {
    append_samples(b.samples, b.n, b.capture_time_s, b.clock_frame);
  }
  analyse_ready_frames(false);
}

// End of input: the resampler's tail, the last frames (zero padding as offline), the smoother's flush.
void LivePipeline::finish_analysis() {
  if (resampler_) {
    const size_t n = resampler_->drain();
    append_samples(resampler_->out(), n, clock_time_[(clock_pos_ + kClockEntries - 1) % kClockEntries], n_samples_ + static_cast<int64_t>(n) - 1);
  }
  analyse_ready_frames(true);
  int64_t pose = next_frame_ - smoother_.delay();
  if (pose < 0) pose = 0;
  while (smoother_.flush(smoothed_.data())) emit_pose(smoothed_.data(), pose++);
  analysis_done_ = true;
  if (!config_.external_threads) frames_ready_.signal();
}

double LivePipeline::input_expected_s() const {
  if (analysis_done_.load(std::memory_order_relaxed)) return std::numeric_limits<double>::infinity();
  if (!paced_ || callback_frames_ <= 0 || input_done_.load(std::memory_order_relaxed)) return 0.0;
  // The next frame needs 16 kHz samples up to the end of its window; callbacks bring callback_frames_
  // device frames every callback period.
  const double missing = static_cast<double>(ac_.window_start(next_frame_) + ac_.window_samples() - n_samples_);
  if (missing <= 0) return 0.0;
  const double period_s = static_cast<double>(callback_frames_) / source_rate_hz_;
  const double callbacks = std::ceil(missing / ratio_ / static_cast<double>(callback_frames_));
  return last_arrival_s_ + callbacks * period_s - std::min(kArrivalMarginPeriods * period_s, kMaxArrivalMarginS);
}

bool LivePipeline::analysis_step() {
  if (analysis_done_.load(std::memory_order_relaxed)) return false;
  if (staged_) return false;  // its frame waits in the pool's batch
  if (stop_requested_.load(std::memory_order_relaxed)) {  // stop now: what is queued is not analysed
    while (input_->pop(block_)) blocks_discarded_.fetch_add(1, std::memory_order_relaxed);
    finish_analysis();
    return true;
  }
  bool got = false;
  while (!staged_ && input_->pop(block_)) {  // staged: the ring holds its next frames (no more until then)
    got = true;
    handle_block(block_);
  }
  if (!got && !staged_ && input_done_.load()) {
    while (!staged_ && input_->pop(block_)) handle_block(block_);
    if (!staged_) finish_analysis();
    return true;
  }
  return got;
}

// Idle: sleep until the callback that completes the next frame is due, then poll (the audio
// callback never signals: it stays free of syscalls).
void LivePipeline::analysis_loop() {
  while (!analysis_done_.load(std::memory_order_relaxed)) {
    if (analysis_step()) continue;
    idle_until(input_expected_s());
    analysis_wakeups_.fetch_add(1, std::memory_order_relaxed);
  }
}

void LivePipeline::deliver(FaceFrame& f) {
  if (drain_started_s_ < 0 && analysis_done_.load()) drain_started_s_ = steady_now_s();
  const bool late = !config_.lossless && drain_started_s_ >= 0 && steady_now_s() - drain_started_s_ > config_.sink_drain_timeout_s;
  if (sink_write_failed_ || late) {
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  f.emit_time_s = steady_now_s();
  if (!sink_->write(f)) {
    sink_write_failed_ = true;
    sink_error_ = sink_->error();
    sink_failed_ = true;
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  frames_emitted_.fetch_add(1, std::memory_order_relaxed);
  if (f.capture_time_s > 0) {
    record(newest_hist_.get(), newest_max_ms_, 1000.0 * (f.emit_time_s - f.capture_time_s));
    record(service_hist_.get(), service_max_ms_, 1000.0 * (f.emit_time_s - f.ready_time_s));
    record(latency_hist_.get(), latency_max_ms_, 1000.0 * (f.emit_time_s - f.pose_capture_time_s));
  }
}

bool LivePipeline::sink_step() {
  if (sink_done_.load(std::memory_order_relaxed)) return false;
  if (drain_started_s_ < 0 && analysis_done_.load()) drain_started_s_ = steady_now_s();
  bool got = false;
  while (frames_.try_dequeue(sink_frame_)) {
    got = true;
    deliver(sink_frame_);
  }
  if (!got && drain_started_s_ >= 0) {
    // Analysis finished before this check: one last look catches a frame enqueued in between.
    if (frames_.try_dequeue(sink_frame_)) {
      deliver(sink_frame_);
      return true;
    }
    if (!sink_write_failed_ && !sink_->finish()) sink_error_ = sink_->error();
    if (sink_error_.empty()) sink_error_ = sink_->error();
    sink_done_ = true;
    return true;
  }
  return got;
}

// Idle: wait for the analysis thread's signal (a frame queued, or analysis finished); the timeout
// only bounds the drain deadline check.
void LivePipeline::sink_loop() {
  while (!sink_done_.load(std::memory_order_relaxed)) {
    if (sink_step()) continue;
    if (frames_ready_.wait(static_cast<std::int64_t>(kMaxIdleSleepS * 1e6)))
      while (frames_ready_.tryWait()) {
      }
    sink_wakeups_.fetch_add(1, std::memory_order_relaxed);
  }
}

bool LivePipeline::service() {
  const bool a = analysis_step();
  const bool b = sink_step();
  return a || b;
}

LiveStats LivePipeline::stats() const {
  LiveStats s;
  s.frames_emitted = frames_emitted_.load();
  s.frames_dropped = frames_dropped_.load();
  s.audio_blocks_dropped = input_->n_dropped_blocks.load();
  s.xruns = input_->n_xruns.load();
  s.audio_blocks_discarded = blocks_discarded_.load();
  s.samples_in = samples_published_.load(std::memory_order_relaxed);
  s.frames_analysed = frames_analysed_.load();
  s.analysis_wakeups = analysis_wakeups_.load();
  s.sink_wakeups = sink_wakeups_.load();
  s.compute_max_ms = 1000.0 * compute_max_s_.load();
  s.compute_mean_ms = s.frames_analysed ? 1000.0 * compute_sum_s_.load() / s.frames_analysed : 0.0;
  s.latency = summarise(snapshot(latency_hist_.get()), latency_max_ms_.load());
  s.newest_latency = summarise(snapshot(newest_hist_.get()), newest_max_ms_.load());
  s.service_latency = summarise(snapshot(service_hist_.get()), service_max_ms_.load());
  s.sink_error = sink_done_.load() ? sink_error_ : "";
  return s;
}

LatencyStats LivePipeline::merged_service_latency(const std::vector<const LivePipeline*>& pipes) {
  std::vector<uint64_t> hist(kLatencyBins + 1, 0);
  double max_ms = 0;
  for (const auto* p : pipes) {
    for (size_t i = 0; i < hist.size(); ++i) hist[i] += p->service_hist_[i].load(std::memory_order_relaxed);
    max_ms = std::max(max_ms, p->service_max_ms_.load());
  }
  return summarise(hist, max_ms);
}

}  // namespace speechface::engine

namespace speechface::engine {

void LivePool::add(LivePipeline* p) {
  if (!p->config_.external_threads) throw std::invalid_argument("LivePool: pipeline was not made with external_threads");
  p->pooled_ = true;
  pipes_.push_back(p);
}

void LivePool::start() {
  scratch_.clear();
  for (int t = 0; t < n_threads_; ++t) scratch_.push_back(std::make_unique<models::WeighterScratch>());
  for (size_t i = 0; i < pipes_.size(); ++i) pipes_[i]->weighter_.fit_scratch(*scratch_[i % static_cast<size_t>(n_threads_)]);
  for (size_t i = 0; i < pipes_.size(); ++i) pipes_[i]->weighter_.share_scratch(scratch_[i % static_cast<size_t>(n_threads_)].get());
  batches_.clear();
  for (int t = 0; t < n_threads_; ++t) batches_.push_back(batch_frames_ > 1 ? std::make_unique<PoolBatch>(batch_frames_) : nullptr);
  for (size_t i = 0; i < pipes_.size(); ++i) {
    PoolBatch* b = batches_[i % static_cast<size_t>(n_threads_)].get();
    if (!b) continue;
    if (!pipes_[i]->weighter_.full_pass()) continue;
    b->fit(pipes_[i]->model_.codebook);
    pipes_[i]->batch_ = b;
  }
  for (int t = 0; t < n_threads_; ++t)
    workers_.emplace_back([this, t] {
      PoolBatch* batch = batches_[static_cast<size_t>(t)].get();
      for (;;) {
        bool busy = false, all_done = true;
        double wake_s = std::numeric_limits<double>::infinity();
        for (size_t i = static_cast<size_t>(t); i < pipes_.size(); i += static_cast<size_t>(n_threads_)) {
          if (batch && batch->batch.full()) busy |= batch->run();
          busy |= pipes_[i]->service();
          all_done &= pipes_[i]->done();
          wake_s = std::min(wake_s, pipes_[i]->input_expected_s());
        }
        if (batch) busy |= batch->run();
        if (all_done && stopping_.load()) break;
        if (!busy) idle_until(all_done ? 0.0 : wake_s);
      }
    });
}

void LivePool::stop() {
  if (workers_.empty()) return;
  for (auto* p : pipes_) p->end_input();
  stopping_ = true;
  for (auto& w : workers_) w.join();
  workers_.clear();
  for (auto* p : pipes_) {
    p->weighter_.share_scratch(nullptr);
    p->batch_ = nullptr;
  }
  scratch_.clear();
  for (auto& b : batches_)
    if (b) batched_frames_ += b->batch.shared_frames;
  batches_.clear();
}

}  // namespace speechface::engine
