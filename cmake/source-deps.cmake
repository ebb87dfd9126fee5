# The core's dependencies for the builds that cannot use the system's (wasm: scripts/build-wasm.sh;
# Windows: scripts/build-windows.sh): zlib and speexdsp compiled from Debian's source packages (the
# scripts fetch them with apt-get source into SPEECHFACE_SOURCE_DEPS; nothing of theirs is kept in git),
# and the header-only ones (Eigen, nlohmann/json, concurrentqueue; for Windows Boost and CLI11 too) from their own include folders, not
# all of /usr/include.
set(SPEECHFACE_SOURCE_DEPS "${CMAKE_BINARY_DIR}/deps" CACHE PATH "folder holding the zlib-* and speexdsp-* sources")
file(GLOB _zlib_dir LIST_DIRECTORIES true "${SPEECHFACE_SOURCE_DEPS}/zlib-*")
file(GLOB _speex_dir LIST_DIRECTORIES true "${SPEECHFACE_SOURCE_DEPS}/speexdsp-*")
list(FILTER _zlib_dir EXCLUDE REGEX "\\.(tar|dsc|gz|xz|bz2)")
list(FILTER _speex_dir EXCLUDE REGEX "\\.(tar|dsc|gz|xz|bz2)")
if(NOT _zlib_dir OR NOT _speex_dir)
  message(FATAL_ERROR "no zlib-* or speexdsp-* source folder in ${SPEECHFACE_SOURCE_DEPS} (scripts/build-wasm.sh and scripts/build-windows.sh fetch them)")
endif()
list(GET _zlib_dir 0 ZLIB_SRC)
list(GET _speex_dir 0 SPEEXDSP_SRC)

add_library(sf_src_zlib STATIC
  ${ZLIB_SRC}/adler32.c ${ZLIB_SRC}/crc32.c ${ZLIB_SRC}/inffast.c ${ZLIB_SRC}/inflate.c ${ZLIB_SRC}/inftrees.c
  ${ZLIB_SRC}/zutil.c ${ZLIB_SRC}/uncompr.c ${ZLIB_SRC}/deflate.c ${ZLIB_SRC}/trees.c ${ZLIB_SRC}/compress.c)
target_include_directories(sf_src_zlib SYSTEM PUBLIC ${ZLIB_SRC})
target_compile_options(sf_src_zlib PRIVATE -w)
add_library(ZLIB::ZLIB ALIAS sf_src_zlib)

# speexdsp's resampler only, floating point, as Debian builds it for amd64 (SSE; emscripten maps it to
# wasm SIMD128): the same operations in the same order as the native library's.
set(_speex_gen "${CMAKE_BINARY_DIR}/speexdsp-include")
file(MAKE_DIRECTORY "${_speex_gen}")
file(WRITE "${_speex_gen}/speexdsp_config_types.h"
  "#ifndef SPEECHFACE_SPEEXDSP_CONFIG_TYPES_H\n#define SPEECHFACE_SPEEXDSP_CONFIG_TYPES_H\n#include <stdint.h>\n"
  "typedef int16_t spx_int16_t;\ntypedef uint16_t spx_uint16_t;\ntypedef int32_t spx_int32_t;\ntypedef uint32_t spx_uint32_t;\n#endif\n")
add_library(sf_src_speexdsp STATIC ${SPEEXDSP_SRC}/libspeexdsp/resample.c)
target_include_directories(sf_src_speexdsp SYSTEM PUBLIC ${SPEEXDSP_SRC}/include ${_speex_gen})
target_compile_definitions(sf_src_speexdsp PRIVATE FLOATING_POINT EXPORT= _USE_SSE _USE_SSE2)
target_compile_options(sf_src_speexdsp PRIVATE -w -msse2)
add_library(PkgConfig::SPEEXDSP ALIAS sf_src_speexdsp)

# Header-only: each from a folder of links to its own include folder.
set(_hdr "${CMAKE_BINARY_DIR}/header-only")
file(MAKE_DIRECTORY "${_hdr}")
set(_header_only nlohmann concurrentqueue)
if(WIN32)
  list(APPEND _header_only boost CLI)  # Beast/Asio and CLI11, for speechface.exe
endif()
foreach(d IN LISTS _header_only)
  if(NOT EXISTS "/usr/include/${d}")
    message(FATAL_ERROR "/usr/include/${d} is missing (scripts/ci/setup.sh installs it)")
  endif()
  file(CREATE_LINK "/usr/include/${d}" "${_hdr}/${d}" SYMBOLIC)
endforeach()
add_library(sf_src_headers INTERFACE)
target_include_directories(sf_src_headers SYSTEM INTERFACE "${_hdr}")
add_library(nlohmann_json::nlohmann_json ALIAS sf_src_headers)
add_library(sf_src_eigen INTERFACE)
target_include_directories(sf_src_eigen SYSTEM INTERFACE /usr/include/eigen3)
add_library(Eigen3::Eigen ALIAS sf_src_eigen)
