# bench/bench_<module>.cpp: Google Benchmark executables (not run by CTest; see docs/).
function(ego3dpose_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} benchmark::benchmark benchmark::benchmark_main)
  target_compile_options(${name} PRIVATE ${EGO3DPOSE_WARNINGS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # tests/support
endfunction()

ego3dpose_bench(bench_preproc ego3dpose::preproc)
if(TARGET ego3dpose_pipeline)
  ego3dpose_bench(bench_pipeline ego3dpose::pipeline)
endif()
if(TARGET ego3dpose_model_train AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_model.cpp)
  ego3dpose_bench(bench_model ego3dpose::model_train)
endif()
if(TARGET ego3dpose_sim AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_sim.cpp)
  ego3dpose_bench(bench_sim ego3dpose::sim ego3dpose::preproc)
endif()
