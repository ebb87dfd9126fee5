// The C API (include/speechface/speechface.h) over LivePipeline: one pipeline per stream, run by
// the popper's thread (external_threads: no thread of the library's own), frames delivered into a
// fixed ring the popper reads.
#include "speechface/speechface.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include "live.h"
#include "models/controls.h"
#include "models/model.h"

namespace {
namespace sf = speechface;

thread_local std::string g_error;

template <typename F>
auto guarded(F&& f, decltype(f()) on_error) noexcept -> decltype(f()) {
  try {
    g_error.clear();
    return f();
  } catch (const std::exception& e) {
    g_error = e.what();
  } catch (...) {
    g_error = "unknown error";
  }
  return on_error;
}

// Frames the pipeline delivers during sf_stream_pop, read back by the same thread.
class RingSink final : public sf::engine::FrameSink {
 public:
  explicit RingSink(size_t capacity) : ring_(capacity) {}
  void begin(const sf::engine::FrameLayout&) override {}
  bool write(const sf::engine::FaceFrame& f) override {
    if (count_ == ring_.size()) {  // cannot happen while the ring is larger than the frame queue
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return true;
    }
    ring_[(head_ + count_) % ring_.size()] = f;
    ++count_;
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "C API"; }
  bool pop(sf::engine::FaceFrame* out) {
    if (!count_) return false;
    *out = ring_[head_];
    head_ = (head_ + 1) % ring_.size();
    --count_;
    return true;
  }
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  std::vector<sf::engine::FaceFrame> ring_;
  size_t head_ = 0, count_ = 0;
  std::atomic<uint64_t> dropped_{0};  // read by sf_stream_stats from any thread
};

}  // namespace

struct sf_model {
  std::unique_ptr<sf::models::Model> owned;
  const sf::models::Model* model = nullptr;
  sf::models::ControlCalibration calibration;
};

struct sf_stream {
  const sf_model* model = nullptr;
  std::unique_ptr<RingSink> sink;
  std::unique_ptr<sf::engine::LivePipeline> pipe;
  bool finished = false;
  double budget_ms = 0;
  std::atomic<uint64_t> popped{0};
};

extern "C" {

const char* sf_version(void) { return SPEECHFACE_VERSION; }
const char* sf_last_error(void) { return g_error.c_str(); }

sf_model* sf_model_builtin(void) {
  return guarded(
      [] {
        auto m = std::make_unique<sf_model>();
        m->model = &sf::models::builtin_model();
        m->calibration = sf::models::calibrate_controls(*m->model);
        return m.release();
      },
      static_cast<sf_model*>(nullptr));
}

sf_model* sf_model_load(const char* path) {
  return guarded(
      [&] {
        if (!path) throw std::invalid_argument("sf_model_load: path is NULL");
        auto m = std::make_unique<sf_model>();
        m->owned = std::make_unique<sf::models::Model>(sf::models::load_model(path));
        m->model = m->owned.get();
        m->calibration = sf::models::calibrate_controls(*m->model);
        return m.release();
      },
      static_cast<sf_model*>(nullptr));
}

void sf_model_free(sf_model* model) { delete model; }

int sf_model_n_coords(const sf_model* m) { return m ? static_cast<int>(m->model->point_columns.size()) : -1; }

const char* sf_model_coord_name(const sf_model* m, int i) {
  if (!m || i < 0 || i >= static_cast<int>(m->model->point_columns.size())) return nullptr;
  return m->model->point_columns[static_cast<size_t>(i)].c_str();
}

int sf_model_supports_control(const sf_model* m, int c) {
  if (!m || c < 0 || c >= SF_NUM_CONTROLS) return 0;
  return m->calibration.control_supported[static_cast<size_t>(c)] ? 1 : 0;
}

const char* sf_control_name(int c, int set) {
  switch (set) {
    case SF_NAMES_ARKIT: return sf::models::arkit_name(c);
    case SF_NAMES_VRM1: return sf::models::vrm1_name(c);
    case SF_NAMES_VRM0: return sf::models::vrm0_name(c);
    default: return "";
  }
}

void sf_options_default(sf_options* o) {
  if (!o) return;
  std::memset(o, 0, sizeof *o);
  o->struct_size = sizeof *o;
  const sf::engine::LiveConfig d;
  o->max_candidates = d.weighter.max_candidates;
  o->smoother_ms = d.triangle_ms;
  o->controls = 1;
  o->speech_threshold_db = d.speech_threshold_db;
  o->queue_blocks = static_cast<int32_t>(d.audio_queue_blocks);
}

sf_stream* sf_stream_create(const sf_model* model, double input_rate_hz, const sf_options* options) {
  return guarded(
      [&] {
        if (!model) throw std::invalid_argument("sf_stream_create: model is NULL");
        if (!(input_rate_hz >= 8000.0 && input_rate_hz <= 192000.0))
          throw std::invalid_argument("sf_stream_create: input rate " + std::to_string(input_rate_hz) + " Hz outside 8000..192000");
        sf_options o;
        sf_options_default(&o);
        if (options) {
          if (options->struct_size < sizeof(sf_options))
            throw std::invalid_argument("sf_stream_create: options->struct_size " + std::to_string(options->struct_size) +
                                        " < " + std::to_string(sizeof(sf_options)) + " (call sf_options_default first)");
          o = *options;
        }
        if (o.max_candidates < 0) throw std::invalid_argument("sf_stream_create: max_candidates < 0");
        if (!(o.smoother_ms >= 1.0 && o.smoother_ms <= 1000.0)) throw std::invalid_argument("sf_stream_create: smoother_ms outside 1..1000");
        if (o.queue_blocks < 4 || o.queue_blocks > 1 << 16) throw std::invalid_argument("sf_stream_create: queue_blocks outside 4..65536");
        if (!std::isfinite(o.speech_threshold_db)) throw std::invalid_argument("sf_stream_create: speech_threshold_db is not finite");
        sf::engine::LiveConfig lc;
        lc.external_threads = true;
        lc.weighter.max_candidates = o.max_candidates;
        lc.triangle_ms = o.smoother_ms;
        lc.controls.enabled = o.controls != 0;
        lc.speech_threshold_db = o.speech_threshold_db;
        lc.audio_queue_blocks = static_cast<size_t>(o.queue_blocks);
        lc.calibration = &model->calibration;
        auto s = std::make_unique<sf_stream>();
        s->model = model;
        s->sink = std::make_unique<RingSink>(2 * lc.frame_queue_frames + 8);
        s->pipe = std::make_unique<sf::engine::LivePipeline>(*model->model, lc);
        const double compute_s = s->pipe->measure_compute_s();
        s->pipe->start(input_rate_hz, s->sink.get());
        s->budget_ms = 1000.0 * (s->pipe->resampler_delay_s() + s->pipe->half_window_s() + s->pipe->smoother_delay_s() + compute_s);
        return s.release();
      },
      static_cast<sf_stream*>(nullptr));
}

int sf_stream_push(sf_stream* s, const float* samples, size_t n) {
  if (!s || (!samples && n) || s->finished) return -1;
  const double now = sf::engine::steady_now_s();
  bool ok = true;
  while (n > 0) {  // BlockQueue::push takes uint32 counts
    const uint32_t k = static_cast<uint32_t>(std::min<size_t>(n, 1u << 20));
    ok &= s->pipe->input().push(samples, k, 1, now);
    samples += k;
    n -= k;
  }
  return ok ? 0 : 1;
}

int sf_stream_pop(sf_stream* s, sf_frame* out) {
  if (!s || !out) return -1;
  if (out->struct_size < sizeof(sf_frame)) {
    g_error = "sf_stream_pop: out->struct_size " + std::to_string(out->struct_size) + " < " + std::to_string(sizeof(sf_frame));
    return -1;
  }
  sf::engine::FaceFrame f;
  bool got = s->sink->pop(&f);
  while (!got && s->pipe->service()) got = s->sink->pop(&f);  // analyse what was pushed, deliver to the ring
  if (!got) return 0;
  out->index = f.index;
  out->pose_time_s = f.pose_time_s;
  out->capture_time_s = f.pose_capture_time_s;
  out->emit_time_s = f.emit_time_s;
  out->speech = f.speech ? 1 : 0;
  out->energy_db = f.energy_db;
  out->aperture_mm = f.aperture_mm;
  out->n_pcs = f.n_pcs;
  out->n_coords = f.n_dims;
  std::copy(f.pcs, f.pcs + f.n_pcs, out->pcs);
  std::copy(f.points, f.points + f.n_dims, out->points);
  out->has_controls = f.has_controls ? 1 : 0;
  for (int c = 0; c < SF_NUM_CONTROLS; ++c) out->controls[c] = f.has_controls ? f.controls[c] : 0.0f;
  s->popped.fetch_add(1, std::memory_order_relaxed);
  return 1;
}

int sf_stream_finish(sf_stream* s) {
  if (!s) return -1;
  s->finished = true;
  s->pipe->end_input();
  return 0;
}

double sf_stream_latency_budget_ms(const sf_stream* s) { return s ? s->budget_ms : -1.0; }

int sf_stream_stats(const sf_stream* s, sf_stats* out) {
  if (!s || !out || out->struct_size < sizeof(sf_stats)) return -1;
  const auto st = s->pipe->stats();
  out->frames_out = s->popped.load(std::memory_order_relaxed);
  out->frames_dropped = st.frames_dropped + s->sink->dropped();
  out->audio_blocks_dropped = st.audio_blocks_dropped;
  out->samples_analysed = st.samples_in;
  out->compute_mean_ms = st.compute_mean_ms;
  out->compute_max_ms = st.compute_max_ms;
  out->latency_p50_ms = st.latency.p50_ms;
  out->latency_p99_ms = st.latency.p99_ms;
  return 0;
}

void sf_stream_destroy(sf_stream* s) {
  if (!s) return;
  s->pipe->end_input();
  while (!s->pipe->done()) s->pipe->service();  // the pipeline's own teardown expects a drained stream
  delete s;
}

}  // extern "C"
