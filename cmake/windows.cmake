# The Windows build, cross-compiled with mingw-w64 (cmake/mingw-w64-x86_64.cmake; scripts/build-windows.sh
# fetches the sources and runs it). What it builds: the core (dsp, models, engine) as speechface.dll,
# exporting only the C API (speechface.def, written here from include/speechface/speechface.h), its mingw
# import library libspeechface.dll.a and an MSVC one (speechface.lib, by dlltool from the .def), the static
# libspeechface.a; an install prefix with the headers, the models, a CMake package and a pkg-config file;
# and the tests that run under Wine (ctest, CMAKE_CROSSCOMPILING_EMULATOR).
# speechface.exe: the io edge (files, devices through PortAudio's and RtAudio's Windows host APIs, sinks,
# serve) and the command line, linked statically against libraries scripts/build-windows.sh cross-builds
# from Debian's source packages into one prefix (CMAKE_FIND_ROOT_PATH).
# Left out on Windows, for good: JACK and ALSA (Linux's), so `speechface latency` (a JACK loopback) and
# `--realtime`'s memory locking; `demo` speaks through espeak-ng, which this build does not carry.
include(cmake/source-deps.cmake)
find_package(Threads REQUIRED)
# An imported static library of the deps prefix, under the name the Linux build's pkg-config gives it.
function(speechface_prefix_library target header file)  # then: the Windows libraries it needs
  string(MAKE_C_IDENTIFIER ${target} _id)
  find_library(${_id}_LIB NAMES ${file} REQUIRED NO_DEFAULT_PATH PATHS ${CMAKE_FIND_ROOT_PATH} PATH_SUFFIXES lib)
  find_path(${_id}_INC ${header} REQUIRED NO_DEFAULT_PATH PATHS ${CMAKE_FIND_ROOT_PATH} PATH_SUFFIXES include)
  add_library(${target} STATIC IMPORTED)
  set_target_properties(${target} PROPERTIES IMPORTED_LOCATION ${${_id}_LIB} INTERFACE_INCLUDE_DIRECTORIES ${${_id}_INC}
    INTERFACE_LINK_LIBRARIES "${ARGN}")
endfunction()
speechface_prefix_library(PkgConfig::SNDFILE sndfile.h libsndfile.a)
speechface_prefix_library(PkgConfig::SOXR soxr.h libsoxr.a)
speechface_prefix_library(PkgConfig::PORTAUDIO portaudio.h libportaudio.a winmm ole32 uuid setupapi)
speechface_prefix_library(PkgConfig::RTAUDIO rtaudio/RtAudio.h librtaudio.a ole32 winmm dsound ksuser mfplat mfuuid wmcodecdspuuid)
set_property(TARGET PkgConfig::RTAUDIO PROPERTY INTERFACE_COMPILE_DEFINITIONS __WINDOWS_DS__ __WINDOWS_WASAPI__)
speechface_prefix_library(PkgConfig::LIBLO lo/lo.h liblo.a ws2_32 iphlpapi)
add_library(sf_win_boost INTERFACE)  # Beast and Asio: header-only, on Winsock; Windows 10's API level
target_link_libraries(sf_win_boost INTERFACE sf_src_headers ws2_32 mswsock)
target_compile_definitions(sf_win_boost INTERFACE _WIN32_WINNT=0x0A00 WIN32_LEAN_AND_MEAN NOMINMAX)
add_library(Boost::headers ALIAS sf_win_boost)
add_library(CLI11::CLI11 ALIAS sf_src_headers)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})  # the DLL beside the programs that load it
add_link_options($<$<CONFIG:Release>:-s>)  # no symbol table in the shipped DLL and programs (1.8 MB of 7.4)
function(speechface_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-psabi)
endfunction()
add_subdirectory(dsp)
add_subdirectory(models)
add_subdirectory(engine)
target_link_libraries(sf_engine PUBLIC sf_src_headers)
add_subdirectory(io)
add_subdirectory(serve)
add_subdirectory(cli)

# speechface.dll: the core's objects, exporting the C API's functions only (the .def, from the header's
# SPEECHFACE_API lines); libspeechface.dll.a (mingw) and speechface.lib (MSVC, by dlltool) import it.
file(STRINGS ${PROJECT_SOURCE_DIR}/include/speechface/speechface.h _api REGEX "^SPEECHFACE_API ")
set(_def "LIBRARY speechface.dll\nEXPORTS\n")
foreach(_line IN LISTS _api)
  string(REGEX MATCH "(speechface_[a-z0-9_]+)\\(" _m "${_line}")
  string(APPEND _def "  ${CMAKE_MATCH_1}\n")
endforeach()
set(SPEECHFACE_DEF ${CMAKE_BINARY_DIR}/speechface.def)
file(WRITE ${SPEECHFACE_DEF} "${_def}")
include(GNUInstallDirs)
set(SPEECHFACE_CORE_OBJECTS $<TARGET_OBJECTS:sf_dsp> $<TARGET_OBJECTS:sf_models> $<TARGET_OBJECTS:sf_engine>)
add_library(speechface_shared SHARED ${SPEECHFACE_CORE_OBJECTS} ${SPEECHFACE_DEF})
add_library(speechface_static STATIC ${SPEECHFACE_CORE_OBJECTS})
foreach(t speechface_shared speechface_static)
  set_target_properties(${t} PROPERTIES OUTPUT_NAME speechface PREFIX "")
  target_include_directories(${t} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endforeach()
set_target_properties(speechface_static PROPERTIES PREFIX "lib")  # libspeechface.a beside speechface.dll
set_target_properties(speechface_shared PROPERTIES IMPORT_PREFIX "lib")  # libspeechface.dll.a
target_link_libraries(speechface_shared PRIVATE sf_src_speexdsp sf_src_zlib Threads::Threads)
target_link_libraries(speechface_static INTERFACE Threads::Threads)
add_library(speechface::speechface ALIAS speechface_shared)
find_program(SPEECHFACE_DLLTOOL NAMES ${CMAKE_DLLTOOL} x86_64-w64-mingw32-dlltool REQUIRED)
add_custom_command(TARGET speechface_shared POST_BUILD
  COMMAND ${SPEECHFACE_DLLTOOL} -m i386:x86-64 -d ${SPEECHFACE_DEF} -D speechface.dll -l ${CMAKE_BINARY_DIR}/speechface.lib
  COMMENT "speechface.lib: the MSVC import library, from speechface.def")
# The static library carries zlib's and speexdsp's objects too: a static link needs no other library.
target_sources(speechface_static PRIVATE $<TARGET_OBJECTS:sf_src_zlib> $<TARGET_OBJECTS:sf_src_speexdsp>)

# Install: bin/speechface.exe and speechface.dll; lib/ the import libraries, the static library, the .def, the CMake
# package and pkg-config file; include/speechface; share/speechface/models. Relocatable.
install(TARGETS speechface_shared speechface_static EXPORT speechfaceTargets
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS speechface RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${SPEECHFACE_DEF} ${CMAKE_BINARY_DIR}/speechface.lib DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/speechface/web PATTERN node_modules EXCLUDE
  PATTERN package*.json EXCLUDE)  # the viewer serve hands out (vendor/ once scripts/web-deps.sh ran)
install(FILES include/speechface/speechface.h include/speechface/speechface.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/speechface)
install(FILES models/builtin/stem-pooled.sfm models/builtin/stem-pooled-20ms.sfm models/builtin/README.md DESTINATION ${CMAKE_INSTALL_DATADIR}/speechface/models)
install(EXPORT speechfaceTargets NAMESPACE speechface:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/speechface)
set(SPEECHFACE_CONFIG_DEPS "find_dependency(Threads)")
set(SPEECHFACE_PC_LIBS_PRIVATE "-lstdc++ -lwinpthread")  # zlib's and speexdsp's objects are in the library
include(cmake/package-files.cmake)

if(SPEECHFACE_TESTS)
  enable_testing()
  add_subdirectory(tests/windows)
endif()
