# models: PCA, codebook training, weighter, synthesis, evaluation, model file. Depends on dsp.
add_library(sf_models trainer.cpp trajectory.cpp weighter.cpp synth.cpp eval.cpp model_file.cpp temp_file.cpp controls.cpp)
target_link_libraries(sf_models PUBLIC sf_dsp Eigen3::Eigen PRIVATE ZLIB::ZLIB nlohmann_json::nlohmann_json)
speechface_warnings(sf_models)
