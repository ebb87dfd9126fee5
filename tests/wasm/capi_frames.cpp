// The native C API's frames at full precision, for the wasm and Windows equality tests (test_node.mjs,
// tests/windows/):
//   capi_frames RATE [--low-latency] [--model PATH] < audio.f32 > frames.txt
// raw mono float32 little-endian PCM at RATE Hz in; one line a frame out: index, aperture, the
// points, the controls (%.17g); on stderr at the end, the frame count and compute per frame. Pushed and popped in 4096-sample blocks, as core.js's analyze().
// --model: a model file by its UTF-8 name (on Windows taken from the UTF-16 command line).
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>
#ifdef _WIN32
#include <fcntl.h>
#include <io.h>
#include <windows.h>
#include <shellapi.h>
#endif

#include "speechface/speechface.h"

namespace {
void print(const speechface_frame& f) {
  std::printf("%lld %.17g", static_cast<long long>(f.index), f.aperture_mm);
  for (int i = 0; i < f.n_coords; ++i) std::printf(" %.17g", f.points[i]);
  for (int c = 0; c < SPEECHFACE_NUM_CONTROLS; ++c) std::printf(" %.9g", f.controls[c]);
  std::printf("\n");
}

// The arguments as UTF-8: on Windows main's argv is in the ANSI code page (a name with ë arrives as ?).
std::vector<std::string> utf8_args(int argc, char** argv) {
#ifdef _WIN32
  (void)argv;
  int n = 0;
  wchar_t** w = CommandLineToArgvW(GetCommandLineW(), &n);
  std::vector<std::string> out;
  for (int i = 0; w && i < n; ++i) {
    const int bytes = WideCharToMultiByte(CP_UTF8, 0, w[i], -1, nullptr, 0, nullptr, nullptr);
    std::string s(bytes > 0 ? bytes - 1 : 0, '\0');
    if (bytes > 1) WideCharToMultiByte(CP_UTF8, 0, w[i], -1, s.data(), bytes, nullptr, nullptr);
    out.push_back(s);
  }
  LocalFree(w);
  return out;
#else
  return std::vector<std::string>(argv, argv + argc);
#endif
}
}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args = utf8_args(argc, argv);
  bool low_latency = false, bad = args.size() < 2;
  std::string model_path;
  for (size_t i = 2; i < args.size(); ++i) {
    if (args[i] == "--low-latency") low_latency = true;
    else if (args[i] == "--model" && i + 1 < args.size()) model_path = args[++i];
    else bad = true;
  }
  if (bad) {
    std::fprintf(stderr, "usage: capi_frames RATE [--low-latency] [--model PATH] < audio.f32\n");
    return 2;
  }
#ifdef _WIN32
  _setmode(_fileno(stdin), _O_BINARY);  // Windows opens stdin as text
#endif
  speechface_options options;
  options.struct_size = sizeof options;
  speechface_options_default(&options);
  options.low_latency = low_latency ? 1 : 0;  // with the built-in's handle: its 20 ms twin
  speechface_model* model = model_path.empty() ? speechface_model_builtin() : speechface_model_load(model_path.c_str());
  speechface_stream* stream = model ? speechface_stream_create(model, std::atof(args[1].c_str()), &options) : nullptr;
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
