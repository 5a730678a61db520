# Helpers that give every target of ours the same warnings, sanitizer flags and include layout.

set(EGO3DPOSE_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wconversion -Wno-sign-conversion -Wnull-dereference
    -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(EGO3DPOSE_WERROR)
  list(APPEND EGO3DPOSE_WARNINGS -Werror)
endif()

if(EGO3DPOSE_SANITIZE)
  # GCC 12's ASan instrumentation makes -Wmaybe-uninitialized fire inside Boost.Beast's HTTP
  # parser (boost::optional storage); a false positive in third-party headers, so not an error.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    list(APPEND EGO3DPOSE_WARNINGS -Wno-maybe-uninitialized)
  endif()
  if(EGO3DPOSE_TSAN)
    # GCC warns that TSan does not model std::atomic_thread_fence, which Boost.Asio and
    # boost::lockfree use in their headers; their fences are not our races to report.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      list(APPEND EGO3DPOSE_WARNINGS -Wno-tsan)
    endif()
    set(EGO3DPOSE_SANITIZER_FLAGS -fsanitize=thread -fno-omit-frame-pointer)
  else()
    set(EGO3DPOSE_SANITIZER_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer
        -fno-sanitize-recover=all)
  endif()
  add_compile_options(${EGO3DPOSE_SANITIZER_FLAGS})
  add_link_options(${EGO3DPOSE_SANITIZER_FLAGS})
endif()

# ego3dpose_module(NAME SOURCES... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One library per src/<module>; its public headers live in include/ego3dpose/<module>/.
function(ego3dpose_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(ego3dpose_${name} STATIC ${ARG_SOURCES})
  add_library(ego3dpose::${name} ALIAS ego3dpose_${name})
  target_include_directories(ego3dpose_${name}
    PUBLIC ${PROJECT_SOURCE_DIR}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ego3dpose_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(ego3dpose_${name} PRIVATE ${EGO3DPOSE_WARNINGS})
endfunction()

# Test executables at -O1 in Release builds: the work they check runs in the libraries (-O3),
# and test code compiles 10-40 % faster at -O1 (half of a cold build is tests; CI's budget).
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  set(EGO3DPOSE_TEST_OPTIONS -O1)
endif()

# ego3dpose_test(NAME SOURCES... DEPS ... [LABELS ...])
function(ego3dpose_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_options(${name} PRIVATE ${EGO3DPOSE_WARNINGS} ${EGO3DPOSE_TEST_OPTIONS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    EGO3DPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    EGO3DPOSE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 LABELS "${ARG_LABELS}"
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endfunction()
