# src/model uses libtorch and core only (no OpenCV), so it also builds against a CUDA libtorch.
file(GLOB model_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(model
  SOURCES ${model_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::torch
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
