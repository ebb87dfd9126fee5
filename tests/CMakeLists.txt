# tests/unit: kernels against independent references (SPTK, closed forms, hand-worked cases, RFCs).
# tests/engine: the engine's streams as their users drive them (Stream itself, the C API, LiveSession,
#   the block queue), threads included: run under TSan too (scripts/test.sh stage 3).
# tests/functional: the real recordings in ../shared/data, the command line, the outside latency rule
#   (skipped with a message when the data are absent; a failure under CI=true).
find_package(GTest REQUIRED)
find_library(SPTK_LIBRARY NAMES SPTK libSPTK.a REQUIRED)
find_path(SPTK_INCLUDE_DIR SPTK.h REQUIRED)

set(SPEECHFACE_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "the shared real recordings")

add_executable(unit_tests
  unit/test_lpc_lsf.cpp unit/test_smoother.cpp unit/test_weighter.cpp unit/test_model_file.cpp
  unit/test_trajectory.cpp unit/test_trainer.cpp unit/test_controls.cpp unit/test_format.cpp unit/test_audio_io.cpp
  unit/test_request_policy.cpp unit/test_cues.cpp unit/test_decimator.cpp)
target_include_directories(unit_tests PRIVATE ${SPTK_INCLUDE_DIR})
target_link_libraries(unit_tests PRIVATE sf_serve sf_io sf_engine ${SPTK_LIBRARY} GTest::gtest_main ZLIB::ZLIB PkgConfig::SNDFILE m)
target_compile_definitions(unit_tests PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_DATA_DIR}" SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(unit_tests DISCOVERY_TIMEOUT 60)

pkg_check_modules(LIBLO_T REQUIRED IMPORTED_TARGET liblo)
add_executable(live_tests engine/test_live.cpp engine/test_capi.cpp engine/test_stream.cpp)
target_link_libraries(live_tests PRIVATE sf_io sf_engine GTest::gtest_main PkgConfig::LIBLO_T nlohmann_json::nlohmann_json)
target_compile_definitions(live_tests PRIVATE SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPEECHFACE_DATA_DIR="${SPEECHFACE_DATA_DIR}")
gtest_discover_tests(live_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

# tests/io: the edge's forms and sinks beside them (the binary frames, UDP and OSC sinks).
add_executable(io_tests io/test_frame_binary.cpp io/test_sinks.cpp)
target_link_libraries(io_tests PRIVATE sf_io sf_engine GTest::gtest_main PkgConfig::LIBLO_T nlohmann_json::nlohmann_json)
gtest_discover_tests(io_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

add_executable(queue_tests engine/test_queue.cpp)
target_link_libraries(queue_tests PRIVATE sf_engine GTest::gtest_main)
gtest_discover_tests(queue_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

add_executable(functional_tests functional/test_stem.cpp functional/test_fixtures.cpp functional/test_cli.cpp functional/test_faults.cpp
  functional/test_vmc.cpp functional/test_loopback.cpp functional/test_fit.cpp)
target_link_libraries(functional_tests PRIVATE sf_io sf_engine GTest::gtest_main PkgConfig::LIBLO_T)
target_compile_definitions(functional_tests PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_DATA_DIR}"
  SPEECHFACE_CLI="$<TARGET_FILE:speechface>" SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(functional_tests speechface)
gtest_discover_tests(functional_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# tests/device: through a real audio server (JACK dummy backend, paced), skipped where jackd cannot start.
pkg_check_modules(JACK REQUIRED IMPORTED_TARGET jack)
add_executable(jack_player device/jack_player.cpp)
target_link_libraries(jack_player PRIVATE PkgConfig::JACK PkgConfig::SNDFILE)
add_executable(device_tests device/test_jack.cpp)
target_link_libraries(device_tests PRIVATE sf_io sf_engine GTest::gtest_main)
target_compile_definitions(device_tests PRIVATE SPEECHFACE_DATA_DIR="${SPEECHFACE_DATA_DIR}"
  SPEECHFACE_CLI="$<TARGET_FILE:speechface>" JACK_PLAYER="$<TARGET_FILE:jack_player>"
  SPEECHFACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(device_tests speechface jack_player)
gtest_discover_tests(device_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# tests/install: the installed package from outside the source tree (relocated prefix, examples/c
# built with CMake and pkg-config, ldd, frames equal to `live --input`).
if(NOT SPEECHFACE_ASAN AND NOT SPEECHFACE_TSAN)  # an instrumented library cannot load into the plain example
add_test(NAME Install.RelocatedPrefixExamplesAndFrames
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${SPEECHFACE_DATA_DIR})
set_tests_properties(Install.RelocatedPrefixExamplesAndFrames PROPERTIES TIMEOUT 300)
# The Python package (python/, ctypes over the C API) installed into a venv with pip, its wheel built,
# and pytest (python/tests) against the installed copy: frames equal the C API's to the float.
add_test(NAME Python.PackageInVenvEqualsCApi
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${SPEECHFACE_DATA_DIR})
set_tests_properties(Python.PackageInVenvEqualsCApi PROPERTIES TIMEOUT 300)
# The Blender add-on (blender/, scripts/blender-addon.sh) installed from its zip into Debian's Blender,
# headless: bakes at 24, 30 and 60 fps equal to the package's at_fps, a glTF round trip, bad input.
add_test(NAME Blender.AddonBakesShapeKeys
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${SPEECHFACE_DATA_DIR})
set_tests_properties(Blender.AddonBakesShapeKeys PROPERTIES TIMEOUT 300)
endif()

# tests/wasm: the browser build (js/dist/speechface.wasm, from scripts/build-wasm.sh) in Node against
# the native C API's frames (capi_frames) at 16, 44.1 and 48 kHz.
add_executable(capi_frames wasm/capi_frames.cpp)
target_link_libraries(capi_frames PRIVATE sf_engine)
add_test(NAME Wasm.NodeFramesEqualNativeCApi
  COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/wasm/test_node.mjs $<TARGET_FILE:capi_frames> ${SPEECHFACE_DATA_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(Wasm.NodeFramesEqualNativeCApi PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
# tests/js: the JS package's types (js/index.d.ts) compile under tsc --strict with an ordinary use, and
# name exactly the fields its objects carry (in Node, on the wasm build).
add_test(NAME Js.TypesCompileAndNameEveryField COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/js/test_types.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Js.TypesCompileAndNameEveryField PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
# The JS package's in-page engine (an AudioWorklet) in a real Chromium on its fake microphone.
add_test(NAME Wasm.PageEngineInRealChromium
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/wasm/test_browser.py $<TARGET_FILE:speechface> $<TARGET_FILE:capi_frames>
          ${SPEECHFACE_DATA_DIR}/stem-e2va/audio/CXYFNE11.wav ${PROJECT_SOURCE_DIR})
set_tests_properties(Wasm.PageEngineInRealChromium PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
# The in-page engine for minutes (SPEECHFACE_BROWSER_SOAK_S, default 180 s; bench/browser_soak.sh runs 30 min): every
# frame, no gap, the worklet's heap still (DevTools' own target for the AudioWorklet), no console error.
add_test(NAME Wasm.SoakInRealChromium COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/wasm/test_soak.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Wasm.SoakInRealChromium PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77 ENVIRONMENT "SPEECHFACE_DATA=${SPEECHFACE_DATA_DIR}")
# The JS package's error paths as a page meets them: a 404 model, a file that is no model, a
# suspended AudioContext, a refused microphone: a SpeechfaceError of its code saying what to do.
add_test(NAME Wasm.ErrorPathsInRealChromium COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/wasm/test_errors.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Wasm.ErrorPathsInRealChromium PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# tests/web: the viewer's 3-D head (three.js from web/vendor/, scripts/web-deps.sh) in a real Chromium:
# dropped .glb avatars (written by three.js' GLTFExporter under Node) and the head as a web-call camera
# through two RTCPeerConnections in one page (audio onset to mouth opening at the far end). Serial: it
# times frames.
add_test(NAME Web.HeadAvatarsAndCallInRealChromium
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/test_head.py ${PROJECT_SOURCE_DIR}
          ${SPEECHFACE_DATA_DIR}/stem-e2va/audio/CXYFNE11.wav)
set_tests_properties(Web.HeadAvatarsAndCallInRealChromium PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

# tests/deploy: three serve replicas behind a real HAProxy, scraped by a real Prometheus (deploy/run.sh
# and the committed configs): spread, kill -9 failover with reconnects, SIGTERM drain, metrics equal to
# what the clients saw, the Origin and Host rules through the balancer. Serial: it times reconnects.
add_test(NAME Deploy.HAProxyPrometheusFailoverDrainOrigins
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/deploy/test_deploy.py $<TARGET_FILE:speechface>
          ${SPEECHFACE_DATA_DIR}/stem-e2va/audio/CXYFNE11.wav)
set_tests_properties(Deploy.HAProxyPrometheusFailoverDrainOrigins PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

# tests/serve: `speechface serve` from outside, as its users reach it: a real Chromium (the viewer,
# its fake microphone playing a real utterance) and a Python WebSocket client (protocol, frames equal
# to `live --input`, every bad input, load cycles, SIGTERM). Debian's python3 (selenium, websockets,
# jsonschema live there).
add_test(NAME Serve.ViewerInRealChromium
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/serve/test_viewer.py $<TARGET_FILE:speechface>
          ${SPEECHFACE_DATA_DIR}/stem-e2va/audio/CXYFNE11.wav)
set_tests_properties(Serve.ViewerInRealChromium PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
add_test(NAME Serve.ProtocolFramesAndFaults
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/serve/test_serve.py $<TARGET_FILE:speechface> ${SPEECHFACE_DATA_DIR})
set_tests_properties(Serve.ProtocolFramesAndFaults PROPERTIES TIMEOUT 600)
if(SPEECHFACE_ASAN OR SPEECHFACE_TSAN)  # sanitizer allocators grow their own memory: RSS flatness in the plain build only
  set_tests_properties(Serve.ProtocolFramesAndFaults PROPERTIES ENVIRONMENT SPEECHFACE_SANITIZED=1)
endif()
