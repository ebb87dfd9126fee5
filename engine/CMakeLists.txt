# engine: corpus glue, evaluation, (live pipeline). Depends on io, models, dsp.
add_library(sf_engine corpus.cpp live.cpp)
target_link_libraries(sf_engine PUBLIC sf_io sf_models sf_dsp)
speechface_warnings(sf_engine)
add_subdirectory(cli)
