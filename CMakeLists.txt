cmake_minimum_required(VERSION 3.20)
project(speechface VERSION 0.6.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # the core's objects also make the shared library
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SPEECHFACE_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(SPEECHFACE_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(SPEECHFACE_ASAN "Build with AddressSanitizer + UBSan" OFF)
option(SPEECHFACE_TSAN "Build with ThreadSanitizer" OFF)
option(SPEECHFACE_FUZZ "Build the libFuzzer targets (clang; everything instrumented, ASan + UBSan)" OFF)

if(SPEECHFACE_ASAN)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SPEECHFACE_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
  set(SPEECHFACE_TESTS OFF)
  set(SPEECHFACE_BENCH OFF)
endif()
if(SPEECHFACE_TSAN)
  add_compile_options(-fsanitize=thread)
  add_link_options(-fsanitize=thread)
endif()

# The browser build (emcmake cmake, scripts/build-wasm.sh): the core and the wasm module only.
if(EMSCRIPTEN)
  set(CMAKE_POSITION_INDEPENDENT_CODE OFF)  # one static module, no dynamic linking
  add_compile_options(-fwasm-exceptions -msimd128)
  add_link_options(-fwasm-exceptions)
  include(cmake/source-deps.cmake)
  add_library(sf_wasm_threads INTERFACE)  # no threads in the wasm core: one stream, driven by its caller
  add_library(Threads::Threads ALIAS sf_wasm_threads)
  function(speechface_warnings target)
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unknown-attributes -Wno-ignored-attributes)
  endfunction()
  add_subdirectory(dsp)
  add_subdirectory(models)
  add_subdirectory(engine)
  target_link_libraries(sf_engine PUBLIC sf_src_headers)
  add_subdirectory(wasm)
  return()
endif()

# The Windows build (mingw-w64 from Linux: scripts/build-windows.sh, cmake/mingw-w64-x86_64.cmake):
# cmake/windows.cmake says what it builds and what it leaves out.
if(WIN32)
  include(cmake/windows.cmake)
  return()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SOXR REQUIRED IMPORTED_TARGET soxr)

# Warnings for our own targets.
function(speechface_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  # -Wpsabi notes that a 32-byte vector passed by value has another ABI without AVX: the kernels'
  # vector helpers are internal and inlined into each clone, so no call crosses that boundary.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-psabi)
  endif()
endfunction()

add_subdirectory(dsp)
add_subdirectory(models)
add_subdirectory(engine)
add_subdirectory(io)
add_subdirectory(serve)
add_subdirectory(cli)

# The installable library: the core's objects (dsp, models, engine) as libspeechface.so (exporting
# only the C API of include/speechface/speechface.h) and libspeechface.a.
include(GNUInstallDirs)
set(SPEECHFACE_CORE_OBJECTS $<TARGET_OBJECTS:sf_dsp> $<TARGET_OBJECTS:sf_models> $<TARGET_OBJECTS:sf_engine>)
add_library(speechface_shared SHARED ${SPEECHFACE_CORE_OBJECTS})
add_library(speechface_static STATIC ${SPEECHFACE_CORE_OBJECTS})
foreach(t speechface_shared speechface_static)
  set_target_properties(${t} PROPERTIES OUTPUT_NAME speechface)
  target_include_directories(${t} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endforeach()
pkg_check_modules(SPEEXDSP_LIB REQUIRED IMPORTED_TARGET speexdsp)
set_target_properties(speechface_shared PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  LINK_FLAGS "-Wl,--version-script=${PROJECT_SOURCE_DIR}/engine/speechface.map -Wl,--exclude-libs,ALL"
  LINK_DEPENDS ${PROJECT_SOURCE_DIR}/engine/speechface.map)
target_link_libraries(speechface_shared PRIVATE PkgConfig::SPEEXDSP_LIB ZLIB::ZLIB Threads::Threads)
target_link_libraries(speechface_static INTERFACE $<BUILD_INTERFACE:PkgConfig::SPEEXDSP_LIB> ZLIB::ZLIB Threads::Threads
  $<INSTALL_INTERFACE:speexdsp>)
add_library(speechface::speechface ALIAS speechface_shared)

if(SPEECHFACE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SPEECHFACE_BENCH)
  add_subdirectory(bench)
endif()
if(SPEECHFACE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# cmake --install build --prefix P: bin/speechface, the library (shared + static), the headers,
# share/speechface/ (built-in model, web viewer), a CMake package (find_package(speechface CONFIG),
# target speechface::speechface) and a pkg-config file. Relocatable: nothing records the prefix.
install(TARGETS speechface RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS speechface_shared speechface_static EXPORT speechfaceTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES include/speechface/speechface.h include/speechface/speechface.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/speechface)
install(FILES models/builtin/stem-pooled.sfm models/builtin/stem-pooled-20ms.sfm models/builtin/README.md DESTINATION ${CMAKE_INSTALL_DATADIR}/speechface/models)
install(DIRECTORY web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/speechface/web PATTERN node_modules EXCLUDE)  # vendor/ once scripts/web-deps.sh ran
install(DIRECTORY js/ DESTINATION ${CMAKE_INSTALL_DATADIR}/speechface/js PATTERN node_modules EXCLUDE)  # the in-page engine (dist/ once built)
install(EXPORT speechfaceTargets NAMESPACE speechface:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/speechface)
set(SPEECHFACE_CONFIG_DEPS "find_dependency(ZLIB)\nfind_dependency(Threads)")
set(SPEECHFACE_PC_LIBS_PRIVATE "-lspeexdsp -lz -lpthread -lstdc++ -lm")
include(cmake/package-files.cmake)
