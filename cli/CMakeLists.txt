# The speechface command-line tool: one file per subcommand (commands.h), main.cpp dispatches. It calls
# the library (engine) and the edge (io); nothing in the library depends on it.
add_executable(speechface main.cpp common.cpp train.cpp synth.cpp eval.cpp analyze.cpp live.cpp demo.cpp serve.cpp latency.cpp)
target_link_libraries(speechface PRIVATE sf_io sf_engine CLI11::CLI11 nlohmann_json::nlohmann_json)
speechface_warnings(speechface)
