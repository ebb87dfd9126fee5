# The Windows build's tests (cmake/windows.cmake), run by ctest under Wine: CMAKE_CROSSCOMPILING_EMULATOR
# (scripts/wine-run.sh) runs the .exe targets, and test_windows.sh drives the ones that need the Linux
# build beside them (its reference frames) or the install prefix. tests/windows/README.md lists what
# runs here and what does not, and why.
set(SPEECHFACE_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "the shared real recordings")
set(SPEECHFACE_LINUX_BUILD "${PROJECT_SOURCE_DIR}/build" CACHE PATH "the native Linux build (its capi_frames: the reference frames)")

# GoogleTest from Debian's sources (libgtest-dev ships them in /usr/src/googletest), built by mingw.
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)

# The Linux suites' files that run on Windows unchanged (tests/windows/README.md lists the others and
# why), each test a ctest test, listed under Wine when ctest runs: the unit tests but SPTK's, the C API's
# and the core Stream's tests, and the functional tests on the real recordings that call the library (not the CLI).
include(GoogleTest)
set(_defs SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPEECHFACE_DATA_DIR="${SPEECHFACE_DATA_DIR}")
add_executable(unit_tests ../unit/test_smoother.cpp ../unit/test_weighter.cpp ../unit/test_model_file.cpp
  ../unit/test_trajectory.cpp ../unit/test_trainer.cpp ../unit/test_controls.cpp ../unit/test_format.cpp
  ../unit/test_audio_io.cpp ../unit/test_request_policy.cpp ../unit/test_cues.cpp)
target_link_libraries(unit_tests PRIVATE sf_serve sf_io sf_engine GTest::gtest_main ZLIB::ZLIB PkgConfig::SNDFILE)
add_executable(capi_tests ../engine/test_capi.cpp ../engine/test_stream.cpp)
target_link_libraries(capi_tests PRIVATE sf_io sf_engine GTest::gtest_main)
add_executable(functional_tests ../functional/test_stem.cpp ../functional/test_fixtures.cpp)
target_link_libraries(functional_tests PRIVATE sf_io sf_engine GTest::gtest_main)
foreach(t unit_tests capi_tests functional_tests)
  target_compile_definitions(${t} PRIVATE ${_defs})
  gtest_discover_tests(${t} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 TEST_PREFIX "Windows." PROPERTIES TIMEOUT 600
    ENVIRONMENT "CI=$ENV{CI}")
endforeach()

# The lock-free audio block queue under randomised timing, on Windows' threads.
add_executable(queue_tests ../engine/test_queue.cpp)
target_link_libraries(queue_tests PRIVATE sf_engine GTest::gtest_main)
add_test(NAME Windows.QueueStress COMMAND queue_tests)
set_tests_properties(Windows.QueueStress PROPERTIES TIMEOUT 600)

# The C API's frames through speechface.dll, as an embedder links it (the import library).
add_executable(capi_frames ../wasm/capi_frames.cpp)
target_link_libraries(capi_frames PRIVATE speechface_shared)
set(_t ${CMAKE_CURRENT_SOURCE_DIR}/test_windows.sh)
set(_env "SPEECHFACE_WINDOWS_BUILD=${CMAKE_BINARY_DIR}" "SPEECHFACE_LINUX_BUILD=${SPEECHFACE_LINUX_BUILD}"
         "SPEECHFACE_DATA=${SPEECHFACE_DATA_DIR}" "SPEECHFACE_SOURCE=${PROJECT_SOURCE_DIR}")
# speechface.exe as the Linux tests call a CLI: one program taking the arguments (test_serve.py, test_viewer.py).
file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/speechface-wine
  CONTENT "#!/bin/sh\n# speechface.exe under Wine (scripts/wine-run.sh), for the tests that run a CLI by one path\nexec '${PROJECT_SOURCE_DIR}/scripts/wine-run.sh' '$<TARGET_FILE:speechface>' \"$@\"\n"
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
foreach(what frames imports example exe vmc devices serve viewer zip)
  add_test(NAME Windows.${what} COMMAND bash ${_t} ${what})
  set_tests_properties(Windows.${what} PROPERTIES ENVIRONMENT "${_env}" TIMEOUT 600)
endforeach()
set_tests_properties(Windows.frames PROPERTIES DEPENDS Windows.imports)
# Chromium and the real-time VMC runs time what they see: alone.
set_tests_properties(Windows.viewer Windows.vmc Windows.serve PROPERTIES RUN_SERIAL TRUE)
