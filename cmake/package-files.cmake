# The install prefix's CMake package (find_package(speechface CONFIG): speechface::speechface) and
# pkg-config file, for the Linux and the Windows builds (SPEECHFACE_CONFIG_DEPS and
# SPEECHFACE_PC_LIBS_PRIVATE: what a static link of each needs). Relocatable: nothing records the prefix.
include(CMakePackageConfigHelpers)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfig.cmake.in [=[
@PACKAGE_INIT@
include(CMakeFindDependencyMacro)
@SPEECHFACE_CONFIG_DEPS@
include("${CMAKE_CURRENT_LIST_DIR}/speechfaceTargets.cmake")
if(NOT TARGET speechface::speechface)
  add_library(speechface::speechface INTERFACE IMPORTED)
  set_target_properties(speechface::speechface PROPERTIES INTERFACE_LINK_LIBRARIES speechface::speechface_shared)
endif()
]=])
configure_package_config_file(${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/speechface)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/speechfaceConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/speechface)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/speechface.pc.in [=[
prefix=${pcfiledir}/../..
exec_prefix=${prefix}
libdir=${prefix}/@CMAKE_INSTALL_LIBDIR@
includedir=${prefix}/@CMAKE_INSTALL_INCLUDEDIR@

Name: speechface
Description: speech-driven 60 Hz face frames (points, ARKit blendshapes, VRM visemes)
Version: @PROJECT_VERSION@
Libs: -L${libdir} -lspeechface
Libs.private: @SPEECHFACE_PC_LIBS_PRIVATE@
Cflags: -I${includedir}
]=])
configure_file(${CMAKE_CURRENT_BINARY_DIR}/speechface.pc.in ${CMAKE_CURRENT_BINARY_DIR}/speechface.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/speechface.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
