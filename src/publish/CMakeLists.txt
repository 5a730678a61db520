# Boost.Asio and Beast are header-only in Boost 1.74 (Debian libboost-dev); they stay out of the
# public headers (PoseServer and PoseClient use pimpl), so dependants do not compile them.
find_package(Boost 1.74 REQUIRED)
file(GLOB publish_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(publish
  SOURCES ${publish_sources}
  PUBLIC_DEPS ego3dpose::core Threads::Threads
  PRIVATE_DEPS Boost::headers nlohmann_json::nlohmann_json)
# GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive in
# boost/asio/detail/impl/scheduler.ipp that system-header suppression does not cover).
target_compile_options(ego3dpose_publish PRIVATE -Wno-null-dereference)
