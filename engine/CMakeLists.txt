# engine: the core's live side: frame type, lock-free queues, clock, stream resampler (dsp::Decimator, speexdsp),
# Stream (the core a caller drives on one thread), QueuedStream (a Stream behind a block queue, for
# two threads), LiveSession, Source / FrameSink interfaces, the C API. Depends on
# models and dsp only: no device, file or network library.
if(NOT TARGET PkgConfig::SPEEXDSP)  # the wasm and Windows builds compile it from source (cmake/source-deps.cmake)
  pkg_check_modules(SPEEXDSP REQUIRED IMPORTED_TARGET speexdsp)
endif()
set(SF_ENGINE_SOURCES realtime.cpp queue.cpp resampler.cpp frame.cpp latency.cpp stream.cpp queued_stream.cpp capi.cpp)
if(NOT EMSCRIPTEN)  # the threaded owner of a stream; the browser build drives one Stream itself
  list(APPEND SF_ENGINE_SOURCES session.cpp frame_queue_sink.cpp)
endif()
add_library(sf_engine ${SF_ENGINE_SOURCES})
target_include_directories(sf_engine PUBLIC ${PROJECT_SOURCE_DIR}/include)
set_source_files_properties(capi.cpp PROPERTIES COMPILE_DEFINITIONS "SPEECHFACE_VERSION=\"${PROJECT_VERSION}\"")
target_link_libraries(sf_engine PUBLIC sf_models sf_dsp Threads::Threads PRIVATE PkgConfig::SPEEXDSP)
speechface_warnings(sf_engine)
