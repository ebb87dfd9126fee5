# models: PCA, codebook training, weighter, synthesis, evaluation, model file. Depends on dsp.
add_library(sf_models trainer.cpp trajectory.cpp weighter.cpp synth.cpp eval.cpp model_file.cpp temp_file.cpp)
target_link_libraries(sf_models PUBLIC sf_dsp Eigen3::Eigen PRIVATE ZLIB::ZLIB)
speechface_warnings(sf_models)
