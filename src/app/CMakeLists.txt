# The CLI's subcommands live in a library so tests can drive them without a process.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/app_config.cpp ${CMAKE_CURRENT_SOURCE_DIR}/daemon.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/sources.cpp ${CMAKE_CURRENT_SOURCE_DIR}/serving.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/chart.cpp ${CMAKE_CURRENT_SOURCE_DIR}/synth_setup.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/lifter_data.cpp)
add_library(ego3dpose_cli_lib STATIC ${cli_sources})
target_include_directories(ego3dpose_cli_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ego3dpose_cli_lib PUBLIC ego3dpose::core ego3dpose::preproc CLI11::CLI11)
foreach(module sim data capture publish pipeline model)
  if(TARGET ego3dpose_${module})
    target_link_libraries(ego3dpose_cli_lib PUBLIC ego3dpose::${module})
  endif()
endforeach()
target_compile_options(ego3dpose_cli_lib PRIVATE ${EGO3DPOSE_WARNINGS})
target_compile_definitions(ego3dpose_cli_lib PRIVATE EGO3DPOSE_VERSION="${PROJECT_VERSION}")

function(ego3dpose_program name)
  add_executable(${name} ${name}_main.cpp)
  target_link_libraries(${name} PRIVATE ego3dpose_cli_lib)
  target_compile_options(${name} PRIVATE ${EGO3DPOSE_WARNINGS})
  target_compile_definitions(${name} PRIVATE EGO3DPOSE_VERSION="${PROJECT_VERSION}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION bin)
endfunction()

ego3dpose_program(ego3dpose)   # the CLI
ego3dpose_program(ego3dposed)  # the daemon
