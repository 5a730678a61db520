file(GLOB sim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# zlib: MakeHuman's morph targets come gzipped (.target.gz, src/sim/makehuman_formats.cpp).
find_package(ZLIB REQUIRED)
ego3dpose_module(sim
  SOURCES ${sim_sources}
  # preproc: the direct 256×256 path renders through the serving crop's camera model.
  PUBLIC_DEPS ego3dpose::core ego3dpose::preproc ego3dpose::opencv
  PRIVATE_DEPS nlohmann_json::nlohmann_json Threads::Threads ZLIB::ZLIB)
# Where the built-in joint maps and synth configs live when run from the source tree.
target_compile_definitions(ego3dpose_sim PRIVATE
  EGO3DPOSE_SYNTH_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config/synth")
