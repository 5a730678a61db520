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
foreach(module IN LISTS EGO3DPOSE_MODULES EGO3DPOSE_TORCH_MODULES)
  if(NOT module STREQUAL "core" AND TARGET ego3dpose_${module})
    ego3dpose_test_dir(${module} ego3dpose::${module})
  endif()
endforeach()
if(TARGET ego3dpose_cli_lib)
  ego3dpose_test_dir(app ego3dpose_cli_lib)
endif()
