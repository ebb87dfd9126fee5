# io: the edge (libsndfile, soxr, and later audio devices). Depends on models' data types.
add_library(sf_io files.cpp)
target_link_libraries(sf_io PUBLIC sf_models PRIVATE PkgConfig::SNDFILE PkgConfig::SOXR)
speechface_warnings(sf_io)
