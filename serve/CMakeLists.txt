# serve: the `serve` command's HTTP + WebSocket server (Boost.Beast): the viewer's files, /stream
# (a client's audio in, frames out, on the loop that owns the connection), /frames (the mic's frames
# to viewers), /metrics, /healthz and /readyz; its request rules (origins, hosts, token) and stream
# protocol (the hello, audio messages). Depends on io (the mic, the frame's forms) and engine.
add_library(sf_serve server.cpp ws_session.cpp stream_protocol.cpp request_policy.cpp)
if(NOT WIN32)  # Windows: cmake/windows.cmake's imported Boost
  find_package(Boost 1.74 REQUIRED)  # Beast + Asio, header-only
endif()
target_link_libraries(sf_serve PUBLIC sf_io sf_engine PRIVATE Boost::headers nlohmann_json::nlohmann_json)
set_source_files_properties(server.cpp PROPERTIES COMPILE_DEFINITIONS "SPEECHFACE_WEB_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}/web\"")
speechface_warnings(sf_serve)
