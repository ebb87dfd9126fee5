# io: the edge. Devices (PortAudio, RtAudio; ALSA's messages routed), file playback, files
# (libsndfile, soxr), corpora, sinks (CSV, JSONL, UDP, OSC, VMC via liblo), SVG. Implements the
# engine's Source and FrameSink interfaces.
pkg_check_modules(PORTAUDIO REQUIRED IMPORTED_TARGET portaudio-2.0)
pkg_check_modules(RTAUDIO REQUIRED IMPORTED_TARGET rtaudio)
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
add_library(sf_io files.cpp temp_file.cpp corpus.cpp capture.cpp playback.cpp sinks.cpp plot.cpp)
target_link_libraries(sf_io PUBLIC sf_engine
  PRIVATE PkgConfig::SNDFILE PkgConfig::SOXR PkgConfig::PORTAUDIO PkgConfig::RTAUDIO PkgConfig::LIBLO PkgConfig::ALSA)
speechface_warnings(sf_io)
