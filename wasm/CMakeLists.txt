# wasm: the core (dsp, models, engine: the C API's objects, no io) as speechface.wasm, for the
# browser (an AudioWorklet) and Node. Built with Debian's emscripten by scripts/build-wasm.sh:
#   emcmake cmake -S . -B build-wasm -DSPEECHFACE_SOURCE_DEPS=<folder with the zlib and speexdsp sources>
# A standalone module (no emscripten JS glue): it imports only a few WASI calls and the host's clock
# (imports.js names it), which js/src/core.js provides in any JavaScript environment (a page, a
# worklet, a worker, Node).
add_executable(speechface_wasm bindings.cpp)
set_target_properties(speechface_wasm PROPERTIES OUTPUT_NAME speechface SUFFIX ".wasm")
target_link_libraries(speechface_wasm PRIVATE sf_engine)
speechface_warnings(speechface_wasm)
set(SPEECHFACE_WASM_EXPORTS
  malloc free speechface_version speechface_last_error speechface_last_error_code speechface_strerror
  speechface_model_load_memory speechface_model_free speechface_model_n_coords speechface_model_coord_name
  speechface_model_supports_control speechface_control_name speechface_options_default
  speechface_model_set_low_latency_twin speechface_stream_create speechface_stream_push speechface_stream_pop
  speechface_stream_process speechface_stream_max_frames speechface_stream_finish
  speechface_stream_latency_budget_ms speechface_stream_stats speechface_stream_destroy
  speechface_wasm_layout speechface_wasm_cell_kernel speechface_wasm_force_plain_kernels)
list(TRANSFORM SPEECHFACE_WASM_EXPORTS PREPEND "_")
list(JOIN SPEECHFACE_WASM_EXPORTS "," SPEECHFACE_WASM_EXPORT_LIST)
target_link_options(speechface_wasm PRIVATE -sSTANDALONE_WASM=1 --no-entry -sALLOW_MEMORY_GROWTH=1
  -sINITIAL_MEMORY=16777216 -sEXPORTED_FUNCTIONS=${SPEECHFACE_WASM_EXPORT_LIST} -sERROR_ON_UNDEFINED_SYMBOLS=1
  --js-library ${CMAKE_CURRENT_SOURCE_DIR}/imports.js)
set_property(TARGET speechface_wasm APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/imports.js)
# bench/wasm_profile.sh: the same module with its functions' names, for a profiler to name them.
option(SPEECHFACE_WASM_PROFILING "Keep function names in speechface.wasm (emcc --profiling-funcs)" OFF)
if(SPEECHFACE_WASM_PROFILING)
  target_link_options(speechface_wasm PRIVATE --profiling-funcs)
endif()
