// The native C API's frames at full precision, for the wasm equality test (test_node.mjs):
//   capi_frames RATE [--low-latency] < audio.f32 > frames.txt
// raw mono float32 little-endian PCM at RATE Hz in; one line a frame out: index, aperture, the
// points, the controls (%.17g); on stderr at the end, the frame count and compute per frame. Pushed and popped in 4096-sample blocks, as core.js's analyze().
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "speechface/speechface.h"

namespace {
void print(const speechface_frame& f) {
  std::printf("%lld %.17g", static_cast<long long>(f.index), f.aperture_mm);
  for (int i = 0; i < f.n_coords; ++i) std::printf(" %.17g", f.points[i]);
  for (int c = 0; c < SPEECHFACE_NUM_CONTROLS; ++c) std::printf(" %.9g", f.controls[c]);
  std::printf("\n");
}
}  // namespace

int main(int argc, char** argv) {
  const bool low_latency = argc == 3 && std::string(argv[2]) == "--low-latency";
  if (argc != 2 && !low_latency) {
    std::fprintf(stderr, "usage: capi_frames RATE [--low-latency] < audio.f32\n");
    return 2;
  }
  speechface_options options;
  options.struct_size = sizeof options;
  speechface_options_default(&options);
  options.low_latency = low_latency ? 1 : 0;  // with the built-in's handle: its 20 ms twin
  speechface_model* model = speechface_model_builtin();
  speechface_stream* stream = model ? speechface_stream_create(model, std::atof(argv[1]), &options) : nullptr;
  if (!stream) {
    std::fprintf(stderr, "capi_frames: %s\n", speechface_last_error());
    return 1;
  }
  std::vector<float> block(4096);
  speechface_frame f;
  f.struct_size = sizeof f;
  for (size_t n; (n = std::fread(block.data(), sizeof(float), block.size(), stdin)) > 0;) {
    if (speechface_stream_push(stream, block.data(), n) != 0) {
      std::fprintf(stderr, "capi_frames: push: %s\n", speechface_last_error());
      return 1;
    }
    while (speechface_stream_pop(stream, &f) == 1) print(f);
  }
  speechface_stream_finish(stream);
  while (speechface_stream_pop(stream, &f) == 1) print(f);
  speechface_stats st;
  st.struct_size = sizeof st;
  if (speechface_stream_stats(stream, &st) == 0)
    std::fprintf(stderr, "frames=%llu compute_mean_ms=%.4f\n", static_cast<unsigned long long>(st.frames_out), st.compute_mean_ms);
  speechface_stream_destroy(stream);
  speechface_model_free(model);
  return 0;
}
