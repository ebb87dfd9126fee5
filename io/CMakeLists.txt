# io: the edge (libsndfile, soxr, PortAudio, RtAudio, liblo, sockets). Depends on models' data types.
pkg_check_modules(PORTAUDIO REQUIRED IMPORTED_TARGET portaudio-2.0)
pkg_check_modules(RTAUDIO REQUIRED IMPORTED_TARGET rtaudio)
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)
add_library(sf_io files.cpp audio_block.cpp capture.cpp sinks.cpp resampler.cpp plot.cpp)
target_link_libraries(sf_io PUBLIC sf_models Threads::Threads
  PRIVATE PkgConfig::SNDFILE PkgConfig::SOXR PkgConfig::PORTAUDIO PkgConfig::RTAUDIO PkgConfig::LIBLO)
speechface_warnings(sf_io)
