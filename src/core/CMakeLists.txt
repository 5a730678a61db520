file(GLOB core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(core
  SOURCES ${core_sources}
  PUBLIC_DEPS Eigen3::Eigen yaml-cpp::yaml-cpp spdlog::spdlog fmt::fmt
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
