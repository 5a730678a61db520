# Queues, stage threads, daemon lifecycle, metrics, systemd notification. The network is reached
# through an interface, so this module (and its tests, under the sanitizers) needs no libtorch.
file(GLOB pipeline_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(pipeline
  SOURCES ${pipeline_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::preproc ego3dpose::capture ego3dpose::sim ego3dpose::data
    Threads::Threads)
