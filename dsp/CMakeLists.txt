# dsp: signal analysis, smoothing and the decimator to the analysis rate. Depends on nothing of ours.
add_library(sf_dsp simd.cpp analysis.cpp lsf_roots.cpp smoother.cpp decimator.cpp)
target_include_directories(sf_dsp PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sf_dsp PUBLIC Eigen3::Eigen)
speechface_warnings(sf_dsp)
