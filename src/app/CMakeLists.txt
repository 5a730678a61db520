# Two libraries, so tests can drive them without a process: serving (the daemon: its config,
# sources, network adapter and run loop; no training code) and cli_lib (the CLI's subcommands).
set(serving_sources app_config.cpp daemon.cpp sources.cpp serving.cpp)
list(TRANSFORM serving_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
add_library(ego3dpose_serving STATIC ${serving_sources})
target_include_directories(ego3dpose_serving PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ego3dpose_serving PUBLIC ego3dpose::core ego3dpose::preproc ego3dpose::sim
  ego3dpose::data ego3dpose::capture ego3dpose::publish ego3dpose::pipeline ego3dpose::model
  CLI11::CLI11)
target_compile_options(ego3dpose_serving PRIVATE ${EGO3DPOSE_WARNINGS})
target_compile_definitions(ego3dpose_serving PRIVATE EGO3DPOSE_VERSION="${PROJECT_VERSION}")

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/chart.cpp ${CMAKE_CURRENT_SOURCE_DIR}/synth_setup.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/lifter_data.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/rendered_stream.cpp ${CMAKE_CURRENT_SOURCE_DIR}/worker_launcher.cpp)
add_library(ego3dpose_cli_lib STATIC ${cli_sources})
target_link_libraries(ego3dpose_cli_lib PUBLIC ego3dpose_serving ego3dpose::model_train
  ego3dpose::capture_emulator  # `ego3dpose soak` drives the daemon on the emulated kernel
  ego3dpose::calib)            # `ego3dpose calibrate`
target_compile_options(ego3dpose_cli_lib PRIVATE ${EGO3DPOSE_WARNINGS})
target_compile_definitions(ego3dpose_cli_lib PRIVATE EGO3DPOSE_VERSION="${PROJECT_VERSION}")

# ego3dpose_program(NAME LIBRARY): NAME_main.cpp linked to LIBRARY, into bin/ and installed.
function(ego3dpose_program name library)
  add_executable(${name} ${name}_main.cpp)
  target_link_libraries(${name} PRIVATE ${library})
  target_compile_options(${name} PRIVATE ${EGO3DPOSE_WARNINGS})
  target_compile_definitions(${name} PRIVATE EGO3DPOSE_VERSION="${PROJECT_VERSION}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION bin)
endfunction()

ego3dpose_program(ego3dpose ego3dpose_cli_lib)   # the CLI
ego3dpose_program(ego3dposed ego3dpose_serving)  # the daemon
