# tests/<module>/test_<unit>.cpp, one executable per file, linked against its module.
# ego3dpose_test_dir(MODULE DEPS...) adds every test_*.cpp of tests/<module>/.
function(ego3dpose_test_dir module)
  file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/test_*.cpp)
  foreach(source IN LISTS test_sources)
    get_filename_component(stem ${source} NAME_WE)
    ego3dpose_test(${module}_${stem} SOURCES ${source} DEPS ${ARGN} LABELS ${module})
  endforeach()
endfunction()

# Core's tests compare against OpenCV (cv::fisheye, FileStorage), which core itself does not use.
ego3dpose_test_dir(core ego3dpose::core ego3dpose::opencv)
foreach(module IN LISTS EGO3DPOSE_MODULES)
  if(NOT module STREQUAL "core" AND TARGET ego3dpose_${module})
    ego3dpose_test_dir(${module} ego3dpose::${module})
  endif()
endforeach()
# The EgoCap reader's test writes its HDF5 fixtures with the HDF5 C API.
if(TARGET data_test_egocap)
  target_link_libraries(data_test_egocap PRIVATE ego3dpose::hdf5)
endif()
# Sanitizer builds have only model's torch-free part: its tests alone.
if(NOT TARGET ego3dpose_model)
  ego3dpose_test(model_test_checkpoint_format SOURCES model/test_checkpoint_format.cpp
    DEPS ego3dpose::model_format LABELS model)
endif()
if(TARGET ego3dpose_cli_lib)
  ego3dpose_test_dir(app ego3dpose_cli_lib)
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
