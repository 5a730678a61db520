file(GLOB data_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(data
  SOURCES ${data_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::preproc ego3dpose::opencv Threads::Threads
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
