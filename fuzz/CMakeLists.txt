# Fuzz targets, one per parser of outside input (docs/reliability.md "Fuzzing"), in two builds:
# - libFuzzer (-DEGO3DPOSE_FUZZ=ON, clang): the root CMakeLists.txt instruments every library
#   with -fsanitize=fuzzer-no-link,address,undefined; scripts/fuzz.sh runs campaigns.
#   CTest (label "fuzz"): fuzz_<target>_corpus replays every committed seed once (the regression
#   seeds of bugs found); fuzz_<target>_smoke mutates from the seeds for
#   EGO3DPOSE_FUZZ_SMOKE_SECONDS.
# - replay (-DEGO3DPOSE_FUZZ_REPLAY=ON, in a GCC ASan + UBSan tree): the same targets linked to
#   replay_main.cpp, which runs the seeds and then blind mutations for
#   EGO3DPOSE_FUZZ_REPLAY_SECONDS. CI uses it: it reuses the sanitizer tree's objects instead
#   of compiling every module again with clang. CTest: fuzz_<target>_replay (label "fuzz").

set(EGO3DPOSE_FUZZ_SMOKE_SECONDS 30 CACHE STRING "Seconds each fuzz target runs in its CTest smoke test")
set(EGO3DPOSE_FUZZ_REPLAY_SECONDS 5 CACHE STRING "Seconds of mutation in each fuzz_<target>_replay test")

if(EGO3DPOSE_FUZZ)
  set(EGO3DPOSE_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer
      -fno-sanitize-recover=all)
else()
  # The sanitizer flags come from the tree (cmake/Ego3dposeTargets.cmake); the driver is ours.
  set(EGO3DPOSE_FUZZ_FLAGS)
  add_library(ego3dpose_fuzz_replay_main STATIC replay_main.cpp)
  target_compile_options(ego3dpose_fuzz_replay_main PRIVATE ${EGO3DPOSE_WARNINGS})
endif()

# Helpers shared by the targets and the seed generator.
add_library(ego3dpose_fuzz_support STATIC fuzz_support.cpp)
target_include_directories(ego3dpose_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ego3dpose_fuzz_support PUBLIC ego3dpose::core)
target_compile_options(ego3dpose_fuzz_support PRIVATE ${EGO3DPOSE_WARNINGS})

# ego3dpose_fuzzer(NAME MAX_LEN DEPS...): fuzz/fuzz_<NAME>.cpp, seeds in fuzz/corpus/<NAME>/.
function(ego3dpose_fuzzer name max_len)
  set(target fuzz_${name})
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE ego3dpose_fuzz_support ${ARGN})
  target_compile_options(${target} PRIVATE ${EGO3DPOSE_WARNINGS} ${EGO3DPOSE_FUZZ_FLAGS})
  target_link_options(${target} PRIVATE ${EGO3DPOSE_FUZZ_FLAGS})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz/bin)
  set_property(GLOBAL APPEND PROPERTY EGO3DPOSE_FUZZ_TARGETS "${name}:${max_len}")

  set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set(work ${CMAKE_BINARY_DIR}/fuzz/work/${name})
  set(artifacts ${CMAKE_BINARY_DIR}/fuzz/artifacts)
  file(MAKE_DIRECTORY ${work} ${artifacts})
  if(NOT EGO3DPOSE_FUZZ)
    target_link_libraries(${target} PRIVATE ego3dpose_fuzz_replay_main)
    add_test(NAME ${target}_replay
      COMMAND ${target} --seconds ${EGO3DPOSE_FUZZ_REPLAY_SECONDS} --max-len ${max_len}
        --artifact ${artifacts}/${name}-replay- ${seeds})
    set_tests_properties(${target}_replay PROPERTIES LABELS fuzz
      TIMEOUT 300 ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1;UBSAN_OPTIONS=print_stacktrace=1")
    return()
  endif()
  # -runs=0: execute the seeds once each, no mutation.
  add_test(NAME ${target}_corpus
    COMMAND ${target} -runs=0 -timeout=10 -rss_limit_mb=2048 -max_len=${max_len} ${seeds})
  # New inputs go to the scratch folder (the first one), so the committed corpus stays small.
  add_test(NAME ${target}_smoke
    COMMAND ${target} -max_total_time=${EGO3DPOSE_FUZZ_SMOKE_SECONDS} -max_len=${max_len}
      -timeout=10 -rss_limit_mb=2048 -detect_leaks=1 -print_final_stats=1
      -artifact_prefix=${artifacts}/${name}- ${work} ${seeds})
  set_tests_properties(${target}_corpus ${target}_smoke PROPERTIES LABELS fuzz)
  math(EXPR smoke_timeout "${EGO3DPOSE_FUZZ_SMOKE_SECONDS} + 120")
  set_tests_properties(${target}_smoke PROPERTIES
    TIMEOUT ${smoke_timeout} ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1;UBSAN_OPTIONS=print_stacktrace=1")
endfunction()

ego3dpose_fuzzer(config 8192 ego3dpose::preproc ego3dpose::capture ego3dpose::publish
                 ego3dpose::pipeline ego3dpose::sim)
ego3dpose_fuzzer(rig 8192 ego3dpose::core)
ego3dpose_fuzzer(calib_unrealego 4096 ego3dpose::core)
ego3dpose_fuzzer(calib_ocam 4096 ego3dpose::core)
ego3dpose_fuzzer(calib_opencv 4096 ego3dpose::core)
ego3dpose_fuzzer(mjpeg 65536 ego3dpose::capture)
ego3dpose_fuzzer(iio_scan 4096 ego3dpose::capture)
ego3dpose_fuzzer(client_message 2048 ego3dpose::publish)
ego3dpose_fuzzer(client_stream 4096 ego3dpose::publish)
ego3dpose_fuzzer(server_stream 16384 ego3dpose::publish)
ego3dpose_fuzzer(euroc 8192 ego3dpose::data)
ego3dpose_fuzzer(imu_csv 8192 ego3dpose::data)
ego3dpose_fuzzer(frame_json 16384 ego3dpose::data)
ego3dpose_fuzzer(egocap_2d 16384 ego3dpose::data)
ego3dpose_fuzzer(bvh 16384 ego3dpose::sim)
ego3dpose_fuzzer(deepmimic 16384 ego3dpose::sim)
ego3dpose_fuzzer(checkpoint 16384 ego3dpose::model_format)

# The replay driver's own check: a planted bug in a seed, and one only a mutation reaches, must
# each be reported with the failing input saved.
if(NOT EGO3DPOSE_FUZZ)
  add_executable(fuzz_replay_selftest replay_selftest.cpp)
  target_link_libraries(fuzz_replay_selftest PRIVATE ego3dpose_fuzz_replay_main)
  set_target_properties(fuzz_replay_selftest PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz/bin)
  set(selftest_seeds ${CMAKE_CURRENT_SOURCE_DIR}/selftest)
  add_test(NAME fuzz_replay_reports_a_failing_seed
    COMMAND fuzz_replay_selftest --artifact ${CMAKE_BINARY_DIR}/fuzz/artifacts/selftest-seed-
      ${selftest_seeds}/clean_seed ${selftest_seeds}/failing_seed)
  add_test(NAME fuzz_replay_finds_a_failure_by_mutation
    COMMAND fuzz_replay_selftest --seconds 60 --artifact ${CMAKE_BINARY_DIR}/fuzz/artifacts/selftest-mutation-
      ${selftest_seeds}/clean_seed)
  # Passing means: ASan reported the overflow and the driver saved the input (exit status aside).
  # abort_on_error=0: ASan then exits with a status instead of SIGABRT, which CTest would count
  # as a failure whatever the output says.
  set_tests_properties(fuzz_replay_reports_a_failing_seed fuzz_replay_finds_a_failure_by_mutation
    PROPERTIES LABELS fuzz TIMEOUT 120
      ENVIRONMENT "ASAN_OPTIONS=abort_on_error=0:detect_leaks=0;UBSAN_OPTIONS=print_stacktrace=1"
      PASS_REGULAR_EXPRESSION "heap-buffer-overflow.*failing input \\([0-9]+ bytes\\) written to")
endif()

# Writes the generated seeds (wire messages, JPEG frames, frame JSON) into fuzz/corpus/; run by
# hand when a format changes: fuzz/bin/fuzz_make_seeds <source>/fuzz/corpus
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE ego3dpose_fuzz_support ego3dpose::capture
                      ego3dpose::publish ego3dpose::data ego3dpose::model_format)
target_compile_options(fuzz_make_seeds PRIVATE ${EGO3DPOSE_WARNINGS})
set_target_properties(fuzz_make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz/bin)

# The list scripts/fuzz.sh reads: "<target> <max_len>" per line.
get_property(fuzz_targets GLOBAL PROPERTY EGO3DPOSE_FUZZ_TARGETS)
set(manifest "")
foreach(entry IN LISTS fuzz_targets)
  string(REPLACE ":" " " line "${entry}")
  string(APPEND manifest "${line}\n")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/fuzz/targets.txt "${manifest}")
