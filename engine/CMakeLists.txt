# engine: the core's live side: frame type, lock-free queues, clock, stream resampler (speexdsp),
# Stream (the core a caller drives), StreamPool, LiveSession, Source / FrameSink interfaces, the C API. Depends on
# models and dsp only: no device, file or network library.
pkg_check_modules(SPEEXDSP REQUIRED IMPORTED_TARGET speexdsp)
add_library(sf_engine queue.cpp resampler.cpp frame.cpp latency.cpp stream.cpp session.cpp stream_pool.cpp frame_queue_sink.cpp capi.cpp)
target_include_directories(sf_engine PUBLIC ${PROJECT_SOURCE_DIR}/include)
set_source_files_properties(capi.cpp PROPERTIES COMPILE_DEFINITIONS "SPEECHFACE_VERSION=\"${PROJECT_VERSION}\"")
target_link_libraries(sf_engine PUBLIC sf_models sf_dsp Threads::Threads PRIVATE PkgConfig::SPEEXDSP)
speechface_warnings(sf_engine)
