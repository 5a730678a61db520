file(GLOB calib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(calib
  SOURCES ${calib_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::opencv)
