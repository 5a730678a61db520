cmake_minimum_required(VERSION 3.25)

# ccache must be chosen before project() enables the languages.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}" CACHE STRING "")
endif()

project(ego3dpose VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(EGO3DPOSE_SANITIZE "Build only the modules that do not link libtorch, with ASan+UBSan" OFF)
option(EGO3DPOSE_WERROR "Treat warnings in our own code as errors" ON)
option(EGO3DPOSE_BUILD_TESTS "Build the tests" ON)
option(EGO3DPOSE_BUILD_BENCH "Build the benchmarks" ON)
option(EGO3DPOSE_FUZZ "Build the libFuzzer targets of fuzz/ (clang); implies EGO3DPOSE_SANITIZE" OFF)
option(EGO3DPOSE_FUZZ_REPLAY
  "In a sanitizer build, the fuzz targets linked to a seed-replay and mutation driver (no clang)" OFF)
option(EGO3DPOSE_TSAN "The sanitizer build with ThreadSanitizer instead of ASan+UBSan" OFF)
option(EGO3DPOSE_SANITIZE_TORCH
  "The ASan+UBSan build with model and the programs too, linked to the uninstrumented libtorch" OFF)
if(EGO3DPOSE_TSAN)
  set(EGO3DPOSE_SANITIZE ON)
endif()

# Fuzzing builds the same non-libtorch modules as the sanitizer build, with coverage
# instrumentation added to every library so libFuzzer can steer by it (fuzz/CMakeLists.txt).
if(EGO3DPOSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "EGO3DPOSE_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  set(EGO3DPOSE_SANITIZE ON)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Whether model and the programs (src/app) are built. ASan and UBSan check our code even when
# libtorch itself is not instrumented, so the daemon's tests run under them
# (EGO3DPOSE_SANITIZE_TORCH); TSan needs every library instrumented, and fuzzing has no use for
# libtorch, so those builds leave it out.
if(NOT EGO3DPOSE_SANITIZE OR (EGO3DPOSE_SANITIZE_TORCH AND NOT EGO3DPOSE_TSAN AND NOT EGO3DPOSE_FUZZ))
  set(EGO3DPOSE_WITH_TORCH ON)
else()
  set(EGO3DPOSE_WITH_TORCH OFF)
endif()

include(cmake/Ego3dposeTargets.cmake)
include(cmake/Dependencies.cmake)

enable_testing()

# Modules in dependency order (DESIGN.md "Modules"). Without EGO3DPOSE_WITH_TORCH src/model
# builds only its torch-free part (model_format).
set(EGO3DPOSE_MODULES core calib preproc sim data capture publish pipeline model)
set(built_modules ${EGO3DPOSE_MODULES})
foreach(module IN LISTS built_modules)
  add_subdirectory(src/${module})
endforeach()
if(EGO3DPOSE_WITH_TORCH)
  add_subdirectory(src/app)
  include(cmake/Install.cmake)
endif()
# The browser viewer's bundle, which the daemon serves; the sanitizer builds have no use for it.
if(EGO3DPOSE_WITH_TORCH AND NOT EGO3DPOSE_SANITIZE)
  include(cmake/Viewer.cmake)
endif()
if(EGO3DPOSE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(EGO3DPOSE_BUILD_BENCH AND NOT EGO3DPOSE_SANITIZE)
  add_subdirectory(bench)
endif()
if(EGO3DPOSE_FUZZ OR EGO3DPOSE_FUZZ_REPLAY)
  if(EGO3DPOSE_FUZZ_REPLAY AND NOT EGO3DPOSE_SANITIZE)
    message(FATAL_ERROR "EGO3DPOSE_FUZZ_REPLAY needs a sanitizer build (-DEGO3DPOSE_SANITIZE=ON)")
  endif()
  add_subdirectory(fuzz)
endif()
