# Benchmarks: never gate tests. `bash bench/run.sh` runs them all and writes bench/RESULTS.md.
find_package(benchmark REQUIRED)
set(SPEECHFACE_BENCH_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "the shared real recordings")

add_executable(bench_kernels bench_kernels.cpp)
target_link_libraries(bench_kernels PRIVATE sf_io sf_engine benchmark::benchmark PkgConfig::SPEEXDSP_LIB)  # speexdsp beside the decimator
target_compile_definitions(bench_kernels PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_BENCH_DATA_DIR}")
speechface_warnings(bench_kernels)

add_executable(bench_live bench_live.cpp)
target_link_libraries(bench_live PRIVATE sf_io sf_engine)
target_compile_definitions(bench_live PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_BENCH_DATA_DIR}"
  SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
speechface_warnings(bench_live)

add_executable(bench_offline bench_offline.cpp)
target_link_libraries(bench_offline PRIVATE sf_io sf_engine)
target_compile_definitions(bench_offline PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_BENCH_DATA_DIR}")
speechface_warnings(bench_offline)

find_package(Boost 1.74 REQUIRED)
add_executable(bench_serve bench_serve.cpp)
target_link_libraries(bench_serve PRIVATE sf_io sf_engine Boost::headers Threads::Threads)
target_compile_definitions(bench_serve PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_BENCH_DATA_DIR}")
speechface_warnings(bench_serve)

add_executable(bench_browser bench_browser.cpp)
target_link_libraries(bench_browser PRIVATE sf_io)
speechface_warnings(bench_browser)
