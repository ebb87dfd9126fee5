# The speechface command-line tool: parses flags, calls the library (engine) and the edge (io).
add_executable(speechface speechface.cpp live_cmd.cpp latency_cmd.cpp)
target_link_libraries(speechface PRIVATE sf_io sf_engine CLI11::CLI11 nlohmann_json::nlohmann_json)
speechface_warnings(speechface)
