# libjpeg-turbo's TurboJPEG API (Debian libturbojpeg0-dev) decodes the cameras' MJPEG and encodes
# the emulated device's frames.
find_package(PkgConfig REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)

file(GLOB capture_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(capture
  SOURCES ${capture_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::opencv
  PRIVATE_DEPS PkgConfig::TURBOJPEG Threads::Threads)
