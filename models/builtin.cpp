// The built-in model's bytes, embedded at build time (SPEECHFACE_BUILTIN_SFM: models/builtin/
// stem-pooled.sfm), so that an embedder or a moved install needs no file to find.
#include <mutex>
#include <stdexcept>

#include "model.h"

#ifndef SPEECHFACE_BUILTIN_SFM
#error "SPEECHFACE_BUILTIN_SFM must name the built-in model file"
#endif

#ifndef __EMSCRIPTEN__
__asm__(".section .rodata\n"
        ".balign 16\n"
        ".hidden speechface_builtin_sfm_begin\n"
        ".hidden speechface_builtin_sfm_end\n"
        "speechface_builtin_sfm_begin:\n"
        ".incbin \"" SPEECHFACE_BUILTIN_SFM "\"\n"
        "speechface_builtin_sfm_end:\n"
        ".previous\n");
extern "C" const char speechface_builtin_sfm_begin[], speechface_builtin_sfm_end[];
#endif

namespace speechface::models {

#ifdef __EMSCRIPTEN__
// The browser build ships the model beside speechface.wasm (the page fetches it, then
// speechface_model_load_memory): 1.9 MB the module need not carry.
const Model& builtin_model() {
  throw std::runtime_error("this build (wasm) has no embedded model: load stem-pooled.sfm, shipped beside speechface.wasm, with speechface_model_load_memory");
}
#else
const Model& builtin_model() {
  static const Model model = parse_model(speechface_builtin_sfm_begin,
                                         static_cast<size_t>(speechface_builtin_sfm_end - speechface_builtin_sfm_begin),
                                         "built-in model (stem-pooled.sfm)");
  return model;
}
#endif

}  // namespace speechface::models
