# src/model uses libtorch and core only (no OpenCV), so it also builds against a CUDA libtorch.
# Three libraries:
# - model_format: the torch-free model config, the lifter's context row and the checkpoint
#   container, built in every build, the sanitizer and fuzz builds included;
# - model: what serving needs (the networks, checkpoints, the estimator, the lifter);
# - model_train: what the tools add (training, losses, the optimiser, the benchmark).
# The last two are left out of the sanitizer builds unless EGO3DPOSE_SANITIZE_TORCH (Debian's
# libtorch is not built with sanitizers), and that build makes only the daemon's, so the split
# keeps training code out of the daemon and out of the sanitizer build's compile time.
set(model_format_sources ${CMAKE_CURRENT_SOURCE_DIR}/model_config.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint_format.cpp ${CMAKE_CURRENT_SOURCE_DIR}/lifter_context.cpp)
ego3dpose_module(model_format
  SOURCES ${model_format_sources}
  PUBLIC_DEPS ego3dpose::core
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

# The git revision recorded in checkpoints (taken at configure time; re-run cmake to refresh).
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} describe --always --dirty --abbrev=12
  OUTPUT_VARIABLE ego3dpose_revision OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT ego3dpose_revision)
  set(ego3dpose_revision "unknown")
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/checkpoint_format.cpp PROPERTIES
  COMPILE_DEFINITIONS EGO3DPOSE_SOURCE_REVISION="${ego3dpose_revision}")

if(NOT EGO3DPOSE_WITH_TORCH)
  return()
endif()
set(model_serving_sources checkpoint.cpp networks.cpp folded.cpp pose_estimator.cpp geometric_lifter.cpp
    lifter_geometry.cpp)
list(TRANSFORM model_serving_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
file(GLOB model_train_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM model_train_sources ${model_format_sources} ${model_serving_sources})
ego3dpose_module(model
  SOURCES ${model_serving_sources}
  PUBLIC_DEPS ego3dpose::model_format ego3dpose::core ego3dpose::torch
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
ego3dpose_module(model_train
  SOURCES ${model_train_sources}
  PUBLIC_DEPS ego3dpose::model
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# A CUDA build of libtorch has c10d's NCCL group (data_parallel.cpp); Debian's has the header
# but not the code, so it is used only when TorchConfig found CUDA libraries.
if(TORCH_CUDA_LIBRARIES AND EXISTS
   "${TORCH_INSTALL_PREFIX}/include/torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp")
  message(STATUS "data-parallel training: NCCL group for GPUs")
  target_compile_definitions(ego3dpose_model_train PUBLIC EGO3DPOSE_WITH_NCCL USE_C10D_NCCL)
endif()
