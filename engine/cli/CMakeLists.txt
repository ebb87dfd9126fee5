# The speechface command-line tool.
add_executable(speechface speechface.cpp live_cmd.cpp)
target_link_libraries(speechface PRIVATE sf_engine CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(speechface PRIVATE SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
speechface_warnings(speechface)
