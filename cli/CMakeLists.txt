# The speechface command-line tool: one file per subcommand (commands.h), main.cpp dispatches. It calls
# the library (engine) and the edge (io); nothing in the library depends on it.
add_executable(speechface main.cpp common.cpp train.cpp synth.cpp eval.cpp analyze.cpp live.cpp demo.cpp serve.cpp cues.cpp)
if(NOT WIN32)
  target_sources(speechface PRIVATE latency.cpp)  # a JACK loopback: Linux's only
endif()
target_compile_definitions(speechface PRIVATE SPEECHFACE_VERSION="${PROJECT_VERSION}")
target_link_libraries(speechface PRIVATE sf_serve sf_io sf_engine CLI11::CLI11 nlohmann_json::nlohmann_json)
speechface_warnings(speechface)
