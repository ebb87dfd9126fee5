// The built-in models' bytes, embedded at build time (SPEECHFACE_BUILTIN_SFM: models/builtin/
// stem-pooled.sfm; SPEECHFACE_BUILTIN_LOW_LATENCY_SFM: its 20 ms twin), so that an embedder or a
// moved install needs no file to find.
#include <stdexcept>

#include "model.h"

#if !defined(SPEECHFACE_BUILTIN_SFM) || !defined(SPEECHFACE_BUILTIN_LOW_LATENCY_SFM)
#error "SPEECHFACE_BUILTIN_SFM and SPEECHFACE_BUILTIN_LOW_LATENCY_SFM must name the built-in model files"
#endif

#ifndef __EMSCRIPTEN__
// ELF: read-only data, the symbols hidden (not exported from libspeechface.so). PE (Windows): .rdata,
// which has no hidden symbols (the DLL exports only what speechface.def lists) and no .previous.
#ifdef _WIN32
#define SPEECHFACE_EMBED_SECTION ".section .rdata,\"dr\"\n"
#define SPEECHFACE_EMBED_HIDE(name) ""
#define SPEECHFACE_EMBED_DONE ".text\n"
#else
#define SPEECHFACE_EMBED_SECTION ".section .rodata\n"
#define SPEECHFACE_EMBED_HIDE(name) ".hidden " name "_begin\n.hidden " name "_end\n"
#define SPEECHFACE_EMBED_DONE ".previous\n"
#endif
#define SPEECHFACE_EMBED(name, file)              \
  ".balign 16\n" SPEECHFACE_EMBED_HIDE(name)      \
  name "_begin:\n"                                \
  ".incbin \"" file "\"\n" name "_end:\n"
__asm__(SPEECHFACE_EMBED_SECTION
        SPEECHFACE_EMBED("speechface_builtin_sfm", SPEECHFACE_BUILTIN_SFM)
        SPEECHFACE_EMBED("speechface_builtin_ll_sfm", SPEECHFACE_BUILTIN_LOW_LATENCY_SFM)
        SPEECHFACE_EMBED_DONE);
extern "C" const char speechface_builtin_sfm_begin[], speechface_builtin_sfm_end[];
extern "C" const char speechface_builtin_ll_sfm_begin[], speechface_builtin_ll_sfm_end[];
#endif

namespace speechface::models {

#ifdef __EMSCRIPTEN__
// The browser build ships the models beside speechface.wasm (the page fetches one, then
// speechface_model_load_memory): 1.9 MB each the module need not carry.
const Model& builtin_model(bool) {
  throw std::runtime_error("this build (wasm) has no embedded model: load stem-pooled.sfm (or stem-pooled-20ms.sfm), "
                           "shipped beside speechface.wasm, with speechface_model_load_memory");
}
#else
const Model& builtin_model(bool low_latency) {
  if (low_latency) {  // parsed on first use only, each
    static const Model twin = parse_model(speechface_builtin_ll_sfm_begin,
                                          static_cast<size_t>(speechface_builtin_ll_sfm_end - speechface_builtin_ll_sfm_begin),
                                          "built-in low-latency model (stem-pooled-20ms.sfm)");
    return twin;
  }
  static const Model model = [] {
    Model m = parse_model(speechface_builtin_sfm_begin, static_cast<size_t>(speechface_builtin_sfm_end - speechface_builtin_sfm_begin),
                          "built-in model (stem-pooled.sfm)");
    m.low_latency_twin = &builtin_model(true);  // the built-in knows its twin
    return m;
  }();
  return model;
}
#endif

}  // namespace speechface::models
