// speechface: RAII C++ wrappers over the C API (speechface.h). Same contract: units in seconds, Hz,
// mm, dBFS, controls in [0, 1]; per stream one pusher thread (the audio callback) and one popper;
// a Model must outlive its Streams. Errors throw speechface::Error with sf_last_error()'s text.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "speechface.h"

namespace speechface {

struct Error : std::runtime_error {
  Error() : std::runtime_error(sf_last_error()) {}
};

class Model {
 public:
  static Model builtin() { return Model(sf_model_builtin()); }
  static Model load(const std::string& path) { return Model(sf_model_load(path.c_str())); }
  Model(Model&& o) noexcept : m_(std::exchange(o.m_, nullptr)) {}
  Model& operator=(Model&& o) noexcept {
    std::swap(m_, o.m_);
    return *this;
  }
  ~Model() { sf_model_free(m_); }
  int n_coords() const { return sf_model_n_coords(m_); }
  std::string coord_name(int i) const {
    const char* n = sf_model_coord_name(m_, i);
    return n ? n : "";
  }
  bool supports(int control) const { return sf_model_supports_control(m_, control) == 1; }
  const sf_model* get() const { return m_; }

 private:
  explicit Model(sf_model* m) : m_(m) {
    if (!m_) throw Error();
  }
  sf_model* m_;
};

class Stream {
 public:
  Stream(const Model& model, double input_rate_hz, const sf_options* options = nullptr)
      : s_(sf_stream_create(model.get(), input_rate_hz, options)) {
    if (!s_) throw Error();
  }
  Stream(Stream&& o) noexcept : s_(std::exchange(o.s_, nullptr)) {}
  Stream& operator=(Stream&& o) noexcept {
    std::swap(s_, o.s_);
    return *this;
  }
  ~Stream() { sf_stream_destroy(s_); }
  // Real-time safe (audio thread); false if samples were dropped (queue full).
  bool push(const float* samples, size_t n) noexcept { return sf_stream_push(s_, samples, n) == 0; }
  // The next frame, if one is ready (runs the analysis; popper thread).
  std::optional<sf_frame> pop() {
    sf_frame f;
    f.struct_size = sizeof f;
    const int r = sf_stream_pop(s_, &f);
    if (r < 0) throw Error();
    if (r == 0) return std::nullopt;
    return f;
  }
  void finish() { sf_stream_finish(s_); }
  double latency_budget_ms() const { return sf_stream_latency_budget_ms(s_); }
  sf_stats stats() const {
    sf_stats st;
    st.struct_size = sizeof st;
    sf_stream_stats(s_, &st);
    return st;
  }

 private:
  sf_stream* s_;
};

}  // namespace speechface
