# io: the edge. Devices (PortAudio, RtAudio; ALSA's messages routed), file playback, files
# (libsndfile, soxr: audio_file, corpus_file, atomic_file), corpora, sinks (CSV, JSONL, UDP, OSC, VMC via
# liblo), the frame's text and binary forms, SVG, the latency loopback (JACK). Implements the engine's
# Source and FrameSink interfaces. The serve command's server is serve/.
# What differs between Linux and Windows is in one file each: platform_linux.cpp (ALSA's messages, JACK's
# period, POSIX signals) and platform_windows.cpp; the JACK loopback is Linux's only.
add_library(sf_io frame_text.cpp frame_binary.cpp cue_text.cpp audio_file.cpp corpus_file.cpp atomic_file.cpp temp_file.cpp corpus.cpp
  capture.cpp playback.cpp sinks.cpp plot.cpp)
if(WIN32)  # the libraries are cmake/windows.cmake's imported targets
  target_sources(sf_io PRIVATE platform_windows.cpp)
else()
  pkg_check_modules(PORTAUDIO REQUIRED IMPORTED_TARGET portaudio-2.0)
  pkg_check_modules(RTAUDIO REQUIRED IMPORTED_TARGET rtaudio)
  pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)
  pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
  pkg_check_modules(JACK REQUIRED IMPORTED_TARGET jack)
  find_package(Boost 1.74 REQUIRED)  # Asio (the UDP sink), header-only
  target_sources(sf_io PRIVATE platform_linux.cpp loopback.cpp)
  target_link_libraries(sf_io PRIVATE PkgConfig::ALSA PkgConfig::JACK)
endif()
target_link_libraries(sf_io PUBLIC sf_engine
  PRIVATE PkgConfig::SNDFILE PkgConfig::SOXR PkgConfig::PORTAUDIO PkgConfig::RTAUDIO PkgConfig::LIBLO
  Boost::headers nlohmann_json::nlohmann_json)
speechface_warnings(sf_io)
