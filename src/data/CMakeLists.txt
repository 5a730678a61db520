# EgoTAP's EgoCap training annotations are HDF5 (egocap_hdf5.cpp). FindHDF5 compiles a C test
# program, and the project enables only C++.
enable_language(C)
find_package(HDF5 REQUIRED COMPONENTS C)

file(GLOB data_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
ego3dpose_module(data
  SOURCES ${data_sources}
  PUBLIC_DEPS ego3dpose::core ego3dpose::preproc ego3dpose::opencv Threads::Threads
  PRIVATE_DEPS nlohmann_json::nlohmann_json HDF5::HDF5)

# HDF5 under a name visible project-wide (FindHDF5's target is local to this folder), for the
# tests that write HDF5 fixtures.
add_library(ego3dpose_hdf5 INTERFACE)
add_library(ego3dpose::hdf5 ALIAS ego3dpose_hdf5)
target_link_libraries(ego3dpose_hdf5 INTERFACE HDF5::HDF5)
