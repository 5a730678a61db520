# libjpeg-turbo's TurboJPEG API (Debian libturbojpeg0-dev) decodes the cameras' MJPEG and encodes
# the emulated device's frames.
find_package(PkgConfig REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)

file(GLOB capture_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM capture_sources ${CMAKE_CURRENT_SOURCE_DIR}/v4l2_emulator.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/iio_emulator.cpp)
ego3dpose_module(capture
  SOURCES ${capture_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::opencv
  PRIVATE_DEPS PkgConfig::TURBOJPEG Threads::Threads)
# The emulated kernel (cameras and IIO IMUs at the system-call boundary) is for tests and `ego3dpose soak`,
# not for the daemon: a library of its own, which ego3dposed does not link.
ego3dpose_module(capture_emulator
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/v4l2_emulator.cpp ${CMAKE_CURRENT_SOURCE_DIR}/iio_emulator.cpp
  PUBLIC_DEPS ego3dpose::capture
  PRIVATE_DEPS PkgConfig::TURBOJPEG)
