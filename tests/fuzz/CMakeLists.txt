# libFuzzer targets (clang, -DSPEECHFACE_FUZZ=ON): every parser and the per-frame analysis.
# scripts/ci/fuzz.sh builds them in build-fuzz/ and runs them on seeds from tests/fuzz/seeds and
# ../shared/data.
foreach(t manifest trajectory labels audio model analysis stream request)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE sf_serve sf_io sf_engine)
  target_include_directories(fuzz_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
find_package(Boost 1.74 REQUIRED)
target_link_libraries(fuzz_request PRIVATE Boost::headers)
