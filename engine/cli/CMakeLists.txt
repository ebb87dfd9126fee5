# The speechface command-line tool.
add_executable(speechface speechface.cpp)
target_link_libraries(speechface PRIVATE sf_engine CLI11::CLI11 nlohmann_json::nlohmann_json)
speechface_warnings(speechface)
