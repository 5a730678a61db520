# src/model uses libtorch and core only (no OpenCV), so it also builds against a CUDA libtorch.
file(GLOB model_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(model
  SOURCES ${model_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::torch
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

# The git revision recorded in checkpoints (taken at configure time; re-run cmake to refresh).
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} describe --always --dirty --abbrev=12
  OUTPUT_VARIABLE ego3dpose_revision OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT ego3dpose_revision)
  set(ego3dpose_revision "unknown")
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/checkpoint.cpp PROPERTIES
  COMPILE_DEFINITIONS EGO3DPOSE_SOURCE_REVISION="${ego3dpose_revision}")
