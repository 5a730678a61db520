# tests/<module>/test_<unit>.cpp, one executable per file, linked against its module.
# ego3dpose_test_dir(MODULE DEPS...) adds every test_*.cpp of tests/<module>/.
function(ego3dpose_test_dir module)
  file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/test_*.cpp)
  foreach(source IN LISTS test_sources)
    get_filename_component(stem ${source} NAME_WE)
    if(NOT TARGET ${module}_${stem})  # not already added with other dependencies
      ego3dpose_test(${module}_${stem} SOURCES ${source} DEPS ${ARGN} LABELS ${module})
    endif()
  endforeach()
endfunction()

# Core's tests compare against OpenCV (cv::fisheye, FileStorage), which core itself does not use.
ego3dpose_test_dir(core ego3dpose::core ego3dpose::opencv)
# Calibration is tested on targets the renderer draws through a known rig.
ego3dpose_test_dir(calib ego3dpose::calib ego3dpose::sim)
foreach(module IN LISTS EGO3DPOSE_MODULES)
  if(module STREQUAL "capture")
    ego3dpose_test_dir(capture ego3dpose::capture_emulator)  # tested on the emulated kernel
  elseif(NOT module STREQUAL "core" AND NOT module STREQUAL "model" AND TARGET ego3dpose_${module})
    ego3dpose_test_dir(${module} ego3dpose::${module})
  endif()
endforeach()
# model's tests test training too; the checkpoint container's alone is torch-free.
ego3dpose_test(model_test_checkpoint_format SOURCES model/test_checkpoint_format.cpp
  DEPS ego3dpose::model_format LABELS model)
if(TARGET ego3dpose_model_train)
  ego3dpose_test_dir(model ego3dpose::model_train)
  # The data-parallel helpers are internal to src/model (they include libtorch).
  target_include_directories(model_test_data_parallel PRIVATE ${PROJECT_SOURCE_DIR}/src/model)
endif()
# The pipeline and the pose server together: the daemon's threads (ThreadSanitizer in CI).
if(TARGET pipeline_test_pipeline_with_server)
  target_link_libraries(pipeline_test_pipeline_with_server PRIVATE ego3dpose::publish)
endif()
# The live IMU source reads an emulated IIO kernel.
if(TARGET pipeline_test_gravity_source)
  target_link_libraries(pipeline_test_gravity_source PRIVATE ego3dpose::capture_emulator)
endif()
# The EgoCap reader's test writes its HDF5 fixtures with the HDF5 C API.
if(TARGET data_test_egocap)
  target_link_libraries(data_test_egocap PRIVATE ego3dpose::hdf5)
endif()
# The daemon's tests need only the serving library (no training code: the ASan build makes
# just these of the torch-linked tests); the CLI's need its commands.
if(TARGET ego3dpose_cli_lib)
  foreach(stem test_daemon test_daemon_faults test_serving)
    ego3dpose_test(app_${stem} SOURCES app/${stem}.cpp DEPS ego3dpose_serving LABELS app)
  endforeach()
  target_link_libraries(app_test_daemon_faults PRIVATE ego3dpose::capture_emulator)
  ego3dpose_test_dir(app ego3dpose_cli_lib)
endif()

# Data-parallel training starts the real CLI's workers (train --nproc).
if(TARGET app_test_train_data_parallel)
  add_dependencies(app_test_train_data_parallel ego3dpose)
  target_compile_definitions(app_test_train_data_parallel PRIVATE
    EGO3DPOSE_CLI="$<TARGET_FILE:ego3dpose>")
  set_tests_properties(app_test_train_data_parallel PROPERTIES TIMEOUT 300)
endif()

# The daemon's end-to-end tests start the real binary.
if(TARGET app_test_daemon)
  add_dependencies(app_test_daemon ego3dposed)
  target_compile_definitions(app_test_daemon PRIVATE EGO3DPOSED_BIN="$<TARGET_FILE:ego3dposed>")
endif()

# systemd/ego3dpose.service, checked with systemd-analyze against the built daemon.
if(TARGET ego3dposed)
  add_test(NAME systemd_unit
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd/test_unit.sh
            ${PROJECT_SOURCE_DIR}/systemd/ego3dpose.service $<TARGET_FILE:ego3dposed>)
  set_tests_properties(systemd_unit PROPERTIES SKIP_RETURN_CODE 77 LABELS systemd)
endif()

# The shipped model against its model card, on a small held-out sample rendered here.
if(TARGET ego3dpose)
  add_test(NAME shipped_model
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/models/test_shipped_model.sh $<TARGET_FILE:ego3dpose>
            ${PROJECT_SOURCE_DIR}/models/ego3dpose-lite.ckpt
            ${PROJECT_SOURCE_DIR}/models/ego3dpose-lite.card.json)
  set_tests_properties(shipped_model PROPERTIES LABELS model)
endif()

# The installed service's config, installed into a scratch folder: coherent, and the daemon
# started on it reaches a clear start-up result.
if(TARGET ego3dposed AND TARGET ego3dpose)
  add_test(NAME installed_config
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/app/test_installed_config.sh ${CMAKE_COMMAND}
            ${CMAKE_BINARY_DIR})
  set_tests_properties(installed_config PROPERTIES LABELS app TIMEOUT 120)
endif()

# scripts/demo.sh waits for its own daemon, not for whatever listens on its port.
if(TARGET ego3dposed)
  add_test(NAME demo_script
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/app/test_demo.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(demo_script PROPERTIES LABELS app SKIP_RETURN_CODE 77 TIMEOUT 90
    RESOURCE_LOCK port_7450)
endif()

# A short soak: the daemon under every kind of injected fault (ego3dpose soak, docs/reliability.md).
if(TARGET ego3dpose)
  add_test(NAME soak_smoke
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/app/test_soak_smoke.sh $<TARGET_FILE:ego3dpose>
            ${PROJECT_SOURCE_DIR}/models/ego3dpose-lite.ckpt)
  set_tests_properties(soak_smoke PROPERTIES LABELS app)
endif()

# The browser viewer end to end: the daemon serves the bundle, headless Chromium checks the page.
if(TARGET ego3dposed AND TARGET viewer)
  add_test(NAME viewer_page
    COMMAND ${EGO3DPOSE_NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/viewer/test_viewer.mjs
            --daemon $<TARGET_FILE:ego3dposed> --config ${PROJECT_SOURCE_DIR}/config/ego3dpose.yaml
            --screenshot ${CMAKE_CURRENT_BINARY_DIR}/viewer_page.png)
  set_tests_properties(viewer_page PROPERTIES SKIP_RETURN_CODE 77 LABELS viewer TIMEOUT 90)
endif()
