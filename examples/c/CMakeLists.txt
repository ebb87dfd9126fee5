# Builds the C example against an installed speechface:
#   cmake -S examples/c -B build-example -DCMAKE_PREFIX_PATH=/your/prefix && cmake --build build-example
cmake_minimum_required(VERSION 3.20)
project(speechface_example C)
find_package(speechface 0.2 CONFIG REQUIRED)
add_executable(example example.c)
target_link_libraries(example PRIVATE speechface::speechface)
