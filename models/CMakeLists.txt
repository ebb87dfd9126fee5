# models: PCA, codebook training, weighter, synthesis, evaluation, controls, model file, the
# embedded built-in model. Depends on dsp.
set(SPEECHFACE_BUILTIN_SFM "${CMAKE_CURRENT_SOURCE_DIR}/builtin/stem-pooled.sfm")
set(SPEECHFACE_BUILTIN_LOW_LATENCY_SFM "${CMAKE_CURRENT_SOURCE_DIR}/builtin/stem-pooled-20ms.sfm")
add_library(sf_models model.cpp labels.cpp trainer.cpp trajectory.cpp
  weighter/reference.cpp weighter/selection.cpp weighter/distances.cpp weighter/bounded_search.cpp weighter/softmax.cpp
  weighter/layout.cpp weighter/weighter.cpp weighter/batch.cpp weighter/cell_bound.cpp
  synth.cpp eval.cpp fit.cpp model_file.cpp
  controls.cpp cues.cpp builtin.cpp)
target_link_libraries(sf_models PUBLIC sf_dsp Eigen3::Eigen PRIVATE ZLIB::ZLIB nlohmann_json::nlohmann_json)
set_source_files_properties(builtin.cpp PROPERTIES OBJECT_DEPENDS "${SPEECHFACE_BUILTIN_SFM};${SPEECHFACE_BUILTIN_LOW_LATENCY_SFM}"
  COMPILE_DEFINITIONS "SPEECHFACE_BUILTIN_SFM=\"${SPEECHFACE_BUILTIN_SFM}\";SPEECHFACE_BUILTIN_LOW_LATENCY_SFM=\"${SPEECHFACE_BUILTIN_LOW_LATENCY_SFM}\"")
speechface_warnings(sf_models)
