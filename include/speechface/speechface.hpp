// speechface: RAII C++ wrappers over the C API (speechface.h). Same contract: units in seconds, Hz,
// mm, dBFS, controls in [0, 1]; per stream one pusher thread (the audio callback) and one popper;
// a Model must outlive its Streams. Errors throw speechface::Error with speechface_last_error()'s text
// and speechface_last_error_code()'s code.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "speechface.h"

namespace speechface {

struct Error : std::runtime_error {
  Error() : std::runtime_error(speechface_last_error()), code(speechface_last_error_code()) {}
  int code;  // a speechface_error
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
  const speechface_model* get() const { return m_; }

 private:
  explicit Model(speechface_model* m) : m_(m) {
    if (!m_) throw Error();
  }
  speechface_model* m_;
};

class Stream {
 public:
  Stream(const Model& model, double input_rate_hz, const speechface_options* options = nullptr)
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
