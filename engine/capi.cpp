// The C API (include/speechface/speechface.h): a speechface_stream is an engine::QueuedStream (push
// into its block queue, pop = its next() on the popper's thread), or, through
// speechface_stream_process, the engine::Stream inside it driven on one thread with no queue. No
// thread of the library's own.
#include "speechface/speechface.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>

#include "models/controls.h"
#include "models/model.h"
#include "queued_stream.h"

namespace {
namespace sf = speechface;

// This thread's last error: trivially destructible, so touching it (clearing it on success, in push
// too) never allocates or registers a destructor.
thread_local int t_code = SPEECHFACE_OK;
thread_local char t_message[512];

void clear_error() noexcept {
  t_code = SPEECHFACE_OK;
  t_message[0] = '\0';
}

void set_error(int code, const char* message) noexcept {
  t_code = code;
  std::strncpy(t_message, message, sizeof t_message - 1);
  t_message[sizeof t_message - 1] = '\0';
}

// Runs f; an exception becomes the thread's last error and on_error. runtime_error_code: the kind a
// std::runtime_error is in this function (a model file's, or internal).
template <typename F>
auto guarded(int runtime_error_code, F&& f, decltype(f()) on_error) noexcept -> decltype(f()) {
  try {
    clear_error();
    return f();
  } catch (const std::bad_alloc&) {
    set_error(SPEECHFACE_ERROR_NO_MEMORY, "out of memory");
  } catch (const std::invalid_argument& e) {
    set_error(SPEECHFACE_ERROR_ARGUMENT, e.what());
  } catch (const std::exception& e) {
    set_error(runtime_error_code, e.what());
  } catch (...) {
    set_error(SPEECHFACE_ERROR_INTERNAL, "unknown error");
  }
  return on_error;
}

int fail(int code, const char* message) noexcept {
  set_error(code, message);
  return -1;
}
int fail(int code, const std::string& message) noexcept { return fail(code, message.c_str()); }

// A caller's versioned struct: struct_size must at least cover itself.
bool bad_size(uint32_t struct_size, const char* what) noexcept {
  if (struct_size >= sizeof(uint32_t)) return false;
  char b[160];
  std::snprintf(b, sizeof b, "%s->struct_size %u (set it to sizeof the struct)", what, static_cast<unsigned>(struct_size));
  fail(SPEECHFACE_ERROR_ARGUMENT, b);
  return true;
}

// The fields of `ours` that fit in the caller's struct_size (its own struct_size kept).
template <typename T>
void copy_out(const T& ours, T* theirs) noexcept {
  const uint32_t size = theirs->struct_size;
  std::memcpy(reinterpret_cast<char*>(theirs) + sizeof(uint32_t), reinterpret_cast<const char*>(&ours) + sizeof(uint32_t),
              std::min<size_t>(size, sizeof(T)) - sizeof(uint32_t));
}

}  // namespace

struct speechface_model {
  std::unique_ptr<sf::models::Model> owned;
  const sf::models::Model* model = nullptr;
  sf::models::ControlCalibration calibration;
  // Its 20 ms twin's, for options.low_latency (engine::resolve_preset), when it has one.
  sf::models::ControlCalibration twin_calibration;
  std::unique_ptr<speechface_model> attached;  // speechface_model_set_low_latency_twin's (owned)
};

struct speechface_stream {
  std::unique_ptr<sf::engine::QueuedStream> stream;
  std::atomic<bool> finished{false};  // set by finish (any thread), read by push
  // Which contract the caller took first: the queue (push/pop) or one thread (process).
  enum Mode : int { kUnset, kQueued, kDirect };
  std::atomic<int> mode{kUnset};
};

namespace {
// The model's own calibration, and its twin's when it has one.
void calibrate(speechface_model& m) {
  m.calibration = sf::models::calibrate_controls(*m.model);
  if (m.model->low_latency_twin) m.twin_calibration = sf::models::calibrate_controls(*m.model->low_latency_twin);
}

// A stream takes one contract for life: false (and the error set) when it was given the other.
bool take_mode(speechface_stream* s, int mode, const char* fn) noexcept {
  int expected = speechface_stream::kUnset;
  if (s->mode.compare_exchange_strong(expected, mode) || expected == mode) return true;
  char b[200];
  std::snprintf(b, sizeof b, "%s: this stream is used with %s; a stream takes one of push/pop or process", fn,
                expected == speechface_stream::kQueued ? "push/pop" : "process");
  fail(SPEECHFACE_ERROR_STATE, b);
  return false;
}

void frame_out(const sf::engine::FaceFrame& f, speechface_frame* out) noexcept {
  speechface_frame r;
  r.index = f.index;
  r.pose_time_s = f.pose_time_s;
  r.capture_time_s = f.pose_capture_time_s;
  r.emit_time_s = f.emit_time_s;
  r.speech = f.speech ? 1 : 0;
  r.energy_db = f.energy_db;
  r.aperture_mm = f.aperture_mm;
  r.n_pcs = f.n_pcs;
  r.n_coords = f.n_dims;
  std::copy(f.pcs, f.pcs + f.n_pcs, r.pcs);
  std::fill(r.pcs + f.n_pcs, r.pcs + SPEECHFACE_MAX_PCS, 0.0);
  std::copy(f.points, f.points + f.n_dims, r.points);
  std::fill(r.points + f.n_dims, r.points + SPEECHFACE_MAX_POINT_COORDS, 0.0);
  r.has_controls = f.has_controls ? 1 : 0;
  for (int c = 0; c < SPEECHFACE_NUM_CONTROLS; ++c) r.controls[c] = f.has_controls ? f.controls[c] : 0.0f;
  copy_out(r, out);
}
}  // namespace

extern "C" {

const char* speechface_version(void) { return SPEECHFACE_VERSION; }
const char* speechface_last_error(void) { return t_message; }
int speechface_last_error_code(void) { return t_code; }

const char* speechface_strerror(int code) {
  switch (code) {
    case SPEECHFACE_OK: return "no error";
    case SPEECHFACE_ERROR_ARGUMENT: return "bad argument";
    case SPEECHFACE_ERROR_MODEL_FILE: return "bad model file";
    case SPEECHFACE_ERROR_NO_MEMORY: return "out of memory";
    case SPEECHFACE_ERROR_STATE: return "not in this state";
    case SPEECHFACE_ERROR_INTERNAL: return "internal error";
    default: return "unknown error code";
  }
}

speechface_model* speechface_model_builtin(void) {
  return guarded(
      SPEECHFACE_ERROR_INTERNAL,
      [] {
        auto m = std::make_unique<speechface_model>();
        m->model = &sf::models::builtin_model();  // it knows its twin
        calibrate(*m);
        return m.release();
      },
      static_cast<speechface_model*>(nullptr));
}

speechface_model* speechface_model_load(const char* path) {
  return guarded(
      SPEECHFACE_ERROR_MODEL_FILE,
      [&] {
        if (!path) throw std::invalid_argument("speechface_model_load: path is NULL");
        auto m = std::make_unique<speechface_model>();
        m->owned = std::make_unique<sf::models::Model>(sf::models::load_model(path));
        m->model = m->owned.get();
        calibrate(*m);
        return m.release();
      },
      static_cast<speechface_model*>(nullptr));
}

speechface_model* speechface_model_load_memory(const void* bytes, size_t n_bytes, const char* name) {
  return guarded(
      SPEECHFACE_ERROR_MODEL_FILE,
      [&] {
        if (!bytes && n_bytes > 0) throw std::invalid_argument("speechface_model_load_memory: bytes is NULL");
        auto m = std::make_unique<speechface_model>();
        m->owned = std::make_unique<sf::models::Model>(
            sf::models::parse_model(static_cast<const char*>(bytes), n_bytes, name ? name : "model bytes"));
        m->model = m->owned.get();
        calibrate(*m);
        return m.release();
      },
      static_cast<speechface_model*>(nullptr));
}

void speechface_model_free(speechface_model* model) { delete model; }

int speechface_model_n_coords(const speechface_model* m) {
  if (!m) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_model_n_coords: model is NULL");
  clear_error();
  return static_cast<int>(m->model->point_columns.size());
}

const char* speechface_model_coord_name(const speechface_model* m, int i) {
  if (!m || i < 0 || i >= static_cast<int>(m->model->point_columns.size())) {
    fail(SPEECHFACE_ERROR_ARGUMENT, m ? "speechface_model_coord_name: index " + std::to_string(i) + " out of range"
                                      : std::string("speechface_model_coord_name: model is NULL"));
    return nullptr;
  }
  clear_error();
  return m->model->point_columns[static_cast<size_t>(i)].c_str();
}

int speechface_model_supports_control(const speechface_model* m, int c) {
  if (!m) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_model_supports_control: model is NULL");
  if (c < 0 || c >= SPEECHFACE_NUM_CONTROLS)
    return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_model_supports_control: control " + std::to_string(c) + " out of range");
  clear_error();
  return m->calibration.control_supported[static_cast<size_t>(c)] ? 1 : 0;
}

int speechface_model_set_low_latency_twin(speechface_model* m, speechface_model* twin) {
  if (!m || !twin || m == twin)
    return fail(SPEECHFACE_ERROR_ARGUMENT, !m ? "speechface_model_set_low_latency_twin: model is NULL"
                                              : !twin ? "speechface_model_set_low_latency_twin: twin is NULL"
                                                      : "speechface_model_set_low_latency_twin: a model cannot be its own twin");
  if (!m->owned)
    return fail(SPEECHFACE_ERROR_STATE, "speechface_model_set_low_latency_twin: the built-in model has its twin already");
  if (twin->model->point_columns != m->model->point_columns)
    return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_model_set_low_latency_twin: the twin's points differ from the model's");
  clear_error();
  m->attached.reset(twin);
  m->owned->low_latency_twin = twin->model;
  m->twin_calibration = twin->calibration;
  return 0;
}

const char* speechface_control_name(int c, int set) {
  clear_error();
  switch (set) {
    case SPEECHFACE_NAMES_ARKIT: return sf::models::arkit_name(c);
    case SPEECHFACE_NAMES_VRM1: return sf::models::vrm1_name(c);
    case SPEECHFACE_NAMES_VRM0: return sf::models::vrm0_name(c);
    default: return "";
  }
}

void speechface_options_default(speechface_options* o) {
  if (!o || bad_size(o->struct_size, "speechface_options_default: options")) return;
  clear_error();
  const speechface_options d = SPEECHFACE_OPTIONS_INIT;
  copy_out(d, o);
}

speechface_stream* speechface_stream_create(const speechface_model* model, double input_rate_hz, const speechface_options* options) {
  return guarded(
      SPEECHFACE_ERROR_INTERNAL,
      [&] {
        if (!model) throw std::invalid_argument("speechface_stream_create: model is NULL");
        if (!(input_rate_hz >= 8000.0 && input_rate_hz <= 192000.0))
          throw std::invalid_argument("speechface_stream_create: input rate " + std::to_string(input_rate_hz) +
                                      " Hz outside 8000..192000");
        speechface_options o = SPEECHFACE_OPTIONS_INIT;
        if (options) {  // the fields the caller's struct has, over the defaults
          if (options->struct_size < sizeof(uint32_t))
            throw std::invalid_argument("speechface_stream_create: options->struct_size " + std::to_string(options->struct_size) +
                                        " (start from SPEECHFACE_OPTIONS_INIT)");
          std::memcpy(reinterpret_cast<char*>(&o) + sizeof(uint32_t), reinterpret_cast<const char*>(options) + sizeof(uint32_t),
                      std::min<size_t>(options->struct_size, sizeof o) - sizeof(uint32_t));
        }
        if (o.max_candidates < 0) throw std::invalid_argument("speechface_stream_create: max_candidates < 0");
        if (!(o.smoother_ms >= 1.0 && o.smoother_ms <= 1000.0))
          throw std::invalid_argument("speechface_stream_create: smoother_ms outside 1..1000");
        if (o.queue_blocks < 4 || o.queue_blocks > 1 << 16)
          throw std::invalid_argument("speechface_stream_create: queue_blocks outside 4..65536");
        if (!std::isfinite(o.speech_threshold_db)) throw std::invalid_argument("speechface_stream_create: speech_threshold_db is not finite");
        sf::engine::StreamConfig c;
        c.weighter.max_candidates = o.max_candidates;
        c.triangle_ms = o.smoother_ms;
        c.controls.enabled = o.controls != 0;
        c.speech_threshold_db = o.speech_threshold_db;
        c.calibration = &model->calibration;
        const auto preset = sf::engine::resolve_preset(*model->model, c, o.low_latency != 0, &model->twin_calibration);
        sf::engine::QueuedStreamConfig q;
        q.queue_blocks = static_cast<size_t>(o.queue_blocks);
        auto s = std::make_unique<speechface_stream>();
        s->stream = std::make_unique<sf::engine::QueuedStream>(*preset.model, preset.config, input_rate_hz, q);
        return s.release();
      },
      static_cast<speechface_stream*>(nullptr));
}

int speechface_stream_push(speechface_stream* s, const float* samples, size_t n) {
  if (!s) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_push: stream is NULL");
  if (!samples && n) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_push: samples is NULL");
  if (s->finished.load(std::memory_order_acquire))
    return fail(SPEECHFACE_ERROR_STATE, "speechface_stream_push: after speechface_stream_finish");
  if (!take_mode(s, speechface_stream::kQueued, "speechface_stream_push")) return -1;
  clear_error();
  return s->stream->push(samples, n, sf::engine::steady_now_s()) ? 0 : 1;
}

int speechface_stream_pop(speechface_stream* s, speechface_frame* out) {
  if (!s || !out) return fail(SPEECHFACE_ERROR_ARGUMENT, s ? "speechface_stream_pop: out is NULL" : "speechface_stream_pop: stream is NULL");
  if (bad_size(out->struct_size, "speechface_stream_pop: out")) return -1;
  if (!take_mode(s, speechface_stream::kQueued, "speechface_stream_pop")) return -1;
  clear_error();
  const sf::engine::FaceFrame* f = s->stream->next();
  if (!f) return 0;
  frame_out(*f, out);
  return 1;
}

int speechface_stream_max_frames(const speechface_stream* s, size_t n) {
  if (!s) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_max_frames: stream is NULL");
  clear_error();
  const auto& st = s->stream->stream();
  const auto b = st.latency_budget();
  // n input samples complete at most the frames whose windows end within them (and the resampler's
  // held samples); the end completes those still within a window of it, then the smoother's flush.
  const double hop_s = 1.0 / 60.0, n_s = static_cast<double>(n) / st.input_rate_hz();
  const double frames = std::ceil((n_s + b.resampler_s + 0.01) / hop_s) + 1 +
                        (n == 0 ? std::ceil(2 * b.half_window_s / hop_s) + b.smoother_frames + 2 : 0);
  return frames > 1e9 ? fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_max_frames: n too large") : static_cast<int>(frames);
}

int speechface_stream_process(speechface_stream* s, const float* samples, size_t n, speechface_frame* frames, size_t max_frames) {
  if (!s) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_process: stream is NULL");
  if (!samples && n) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_process: samples is NULL");
  if (!frames && max_frames) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_process: frames is NULL");
  if (max_frames && bad_size(frames[0].struct_size, "speechface_stream_process: frames[0]")) return -1;
  const int need = speechface_stream_max_frames(s, n);
  if (need < 0) return -1;
  if (max_frames < static_cast<size_t>(need)) {
    char b[200];
    std::snprintf(b, sizeof b, "speechface_stream_process: room for %zu frames; %zu samples can complete %d "
                  "(speechface_stream_max_frames)", max_frames, n, need);
    return fail(SPEECHFACE_ERROR_ARGUMENT, b);
  }
  if (n && s->finished.load(std::memory_order_acquire))
    return fail(SPEECHFACE_ERROR_STATE, "speechface_stream_process: samples after speechface_stream_finish");
  if (!take_mode(s, speechface_stream::kDirect, "speechface_stream_process")) return -1;
  clear_error();
  sf::engine::Stream& st = s->stream->direct();
  if (n) st.push(samples, n, sf::engine::steady_now_s());
  if (s->finished.load(std::memory_order_acquire)) st.end_input();
  // The caller's frames are of its struct's size: frames[0]'s stride.
  const size_t stride = max_frames ? frames[0].struct_size : 0;
  size_t k = 0;
  while (const sf::engine::FaceFrame* f = st.next()) {
    if (k == max_frames) return fail(SPEECHFACE_ERROR_INTERNAL, "speechface_stream_process: more frames than speechface_stream_max_frames");
    auto* out = reinterpret_cast<speechface_frame*>(reinterpret_cast<char*>(frames) + k * stride);
    out->struct_size = static_cast<uint32_t>(stride);
    frame_out(*f, out);
    ++k;
  }
  return static_cast<int>(k);
}

int speechface_stream_finish(speechface_stream* s) {
  if (!s) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_finish: stream is NULL");
  clear_error();
  s->finished.store(true, std::memory_order_release);
  s->stream->end_input();
  return 0;
}

double speechface_stream_latency_budget_ms(const speechface_stream* s) {
  if (!s) return fail(SPEECHFACE_ERROR_ARGUMENT, "speechface_stream_latency_budget_ms: stream is NULL");
  clear_error();
  return 1000.0 * s->stream->stream().latency_budget().total_s();
}

int speechface_stream_stats(const speechface_stream* s, speechface_stats* out) {
  if (!s || !out) return fail(SPEECHFACE_ERROR_ARGUMENT, s ? "speechface_stream_stats: out is NULL" : "speechface_stream_stats: stream is NULL");
  if (bad_size(out->struct_size, "speechface_stream_stats: out")) return -1;
  clear_error();
  speechface_stats r;
  if (s->mode.load(std::memory_order_acquire) == speechface_stream::kDirect) {  // process: the caller's thread
    const auto st = s->stream->stream().stats();
    r.frames_out = st.frames_out;
    r.audio_blocks_dropped = 0;
    r.samples_analysed = st.samples_in;
    r.compute_mean_ms = st.compute_mean_ms;
    r.compute_max_ms = st.compute_max_ms;
    r.latency_p50_ms = r.latency_p99_ms = 0;
  } else {
    const auto st = s->stream->stats();
    r.frames_out = st.frames_out;
    r.audio_blocks_dropped = st.audio_blocks_dropped;
    r.samples_analysed = st.samples_in;
    r.compute_mean_ms = st.compute_mean_ms;
    r.compute_max_ms = st.compute_max_ms;
    r.latency_p50_ms = st.latency.p50_ms;
    r.latency_p99_ms = st.latency.p99_ms;
  }
  copy_out(r, out);
  return 0;
}

void speechface_stream_destroy(speechface_stream* s) { delete s; }

}  // extern "C"
