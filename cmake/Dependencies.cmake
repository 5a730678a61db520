# Every dependency is a Debian 12 package (scripts/setup.sh installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
# aruco (ChArUco targets) comes with libopencv-contrib-dev, which libopencv-dev depends on.
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(Threads REQUIRED)
if(EGO3DPOSE_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(EGO3DPOSE_WITH_TORCH)
  find_package(CLI11 REQUIRED)
  # Debian's TorchConfig adds its flags to CMAKE_CXX_FLAGS; keep them off the other modules by
  # wrapping the imported target instead.
  set(_saved_cxx_flags "${CMAKE_CXX_FLAGS}")
  find_package(Torch REQUIRED)
  set(CMAKE_CXX_FLAGS "${_saved_cxx_flags}")
  add_library(ego3dpose_torch INTERFACE)
  target_link_libraries(ego3dpose_torch INTERFACE ${TORCH_LIBRARIES})
  target_include_directories(ego3dpose_torch SYSTEM INTERFACE ${TORCH_INCLUDE_DIRS})
  add_library(ego3dpose::torch ALIAS ego3dpose_torch)
  if(EGO3DPOSE_BUILD_BENCH AND NOT EGO3DPOSE_SANITIZE)
    find_package(benchmark REQUIRED)
  endif()
endif()

# yaml-cpp 0.7 on Debian exports the target without a namespace.
if(TARGET yaml-cpp AND NOT TARGET yaml-cpp::yaml-cpp)
  add_library(yaml-cpp::yaml-cpp ALIAS yaml-cpp)
endif()
# OpenCV's config exposes variables, not one target; give it one so modules can say what they use.
add_library(ego3dpose_opencv INTERFACE)
target_include_directories(ego3dpose_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(ego3dpose_opencv INTERFACE ${OpenCV_LIBS})
add_library(ego3dpose::opencv ALIAS ego3dpose_opencv)
