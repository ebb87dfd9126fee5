// speechface: RAII C++ wrappers over the C API (speechface.h). Same contract: units in seconds, Hz,
// mm, dBFS, controls in [0, 1]; per stream one pusher thread (the audio callback) and one popper, or
// one thread calling process(); a Model must outlive its Streams. Errors throw speechface::Error with speechface_last_error()'s text
// and speechface_last_error_code()'s code.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "speechface.h"

namespace speechface {

struct Error : std::runtime_error {
  Error() : std::runtime_error(speechface_last_error()), code(speechface_last_error_code()) {}
  int code;  // a speechface_error
};

// speechface_options as a C++ struct: the defaults are SPEECHFACE_OPTIONS_INIT's.
struct Options {
  int max_candidates = 20;           // softmax over the K nearest codewords (0 = whole codebook)
  double smoother_ms = 100.0;        // causal triangle length
  bool controls = true;              // the avatar controls
  double speech_threshold_db = -45.0;
  int queue_blocks = 512;            // push/pop's input queue, in blocks of up to 512 samples
  bool low_latency = false;          // the low-latency preset
  speechface_options c() const {
    speechface_options o = SPEECHFACE_OPTIONS_INIT;
    o.max_candidates = max_candidates;
    o.smoother_ms = smoother_ms;
    o.controls = controls ? 1 : 0;
    o.speech_threshold_db = speech_threshold_db;
    o.queue_blocks = queue_blocks;
    o.low_latency = low_latency ? 1 : 0;
    return o;
  }
};

class Model {
 public:
  static Model builtin() { return Model(speechface_model_builtin()); }
  static Model load(const std::string& path) { return Model(speechface_model_load(path.c_str())); }
  static Model load_memory(const void* bytes, size_t n, const std::string& name = "model bytes") {
    return Model(speechface_model_load_memory(bytes, n, name.c_str()));
  }
  Model(Model&& o) noexcept : m_(std::exchange(o.m_, nullptr)) {}
  Model& operator=(Model&& o) noexcept {
    std::swap(m_, o.m_);
    return *this;
  }
  ~Model() { speechface_model_free(m_); }
  int n_coords() const { return speechface_model_n_coords(m_); }
  std::string coord_name(int i) const {
    const char* n = speechface_model_coord_name(m_, i);
    return n ? n : "";
  }
  bool supports(int control) const { return speechface_model_supports_control(m_, control) == 1; }
  // The model options.low_latency runs instead (its 20 ms twin); this model owns it afterwards.
  void set_low_latency_twin(Model&& twin) {
    if (speechface_model_set_low_latency_twin(m_, twin.m_) < 0) throw Error();
    twin.m_ = nullptr;
  }
  const speechface_model* get() const { return m_; }

 private:
  explicit Model(speechface_model* m) : m_(m) {
    if (!m_) throw Error();
  }
  speechface_model* m_;
};

class Stream {
 public:
  Stream(const Model& model, double input_rate_hz, const Options& options = {}) : Stream(model, input_rate_hz, options.c()) {}
  Stream(const Model& model, double input_rate_hz, const speechface_options& options)
      : s_(speechface_stream_create(model.get(), input_rate_hz, &options)) {
    if (!s_) throw Error();
  }
  Stream(const Model& model, double input_rate_hz, const speechface_options* options)
      : s_(speechface_stream_create(model.get(), input_rate_hz, options)) {
    if (!s_) throw Error();
  }
  Stream(Stream&& o) noexcept : s_(std::exchange(o.s_, nullptr)) {}
  Stream& operator=(Stream&& o) noexcept {
    std::swap(s_, o.s_);
    return *this;
  }
  ~Stream() { speechface_stream_destroy(s_); }
  // Real-time safe (audio thread); false if samples were dropped (queue full).
  bool push(const float* samples, size_t n) noexcept { return speechface_stream_push(s_, samples, n) == 0; }
  // The next frame, if one is ready (runs the analysis; popper thread).
  std::optional<speechface_frame> pop() {
    speechface_frame f;
    f.struct_size = sizeof f;
    const int r = speechface_stream_pop(s_, &f);
    if (r < 0) throw Error();
    if (r == 0) return std::nullopt;
    return f;
  }
  // One thread, no queue (speechface_stream_process): the frames these samples complete appended to
  // out (after finish(), process(nullptr, 0, out) the last ones). A stream takes push/pop or process.
  void process(const float* samples, size_t n, std::vector<speechface_frame>& out) {
    const int need = speechface_stream_max_frames(s_, n);
    if (need < 0) throw Error();
    const size_t at = out.size();
    speechface_frame blank;
    blank.struct_size = sizeof blank;
    out.resize(at + static_cast<size_t>(need), blank);
    const int k = speechface_stream_process(s_, samples, n, out.data() + at, static_cast<size_t>(need));
    if (k < 0) {
      out.resize(at);
      throw Error();
    }
    out.resize(at + static_cast<size_t>(k));
  }
  void finish() {
    if (speechface_stream_finish(s_) < 0) throw Error();
  }
  double latency_budget_ms() const { return speechface_stream_latency_budget_ms(s_); }
  speechface_stats stats() const {
    speechface_stats st;
    st.struct_size = sizeof st;
    if (speechface_stream_stats(s_, &st) < 0) throw Error();
    return st;
  }

 private:
  speechface_stream* s_;
};

}  // namespace speechface
