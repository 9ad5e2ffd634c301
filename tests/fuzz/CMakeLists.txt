# libFuzzer harnesses for every reader of outside data (docs/fuzzing.md). Built only with
# TANGLE_FUZZ=ON (clang, sanitizers on); `cmake --build B --target tangle_fuzzers` builds them
# and only what they need. Each harness gets a CTest test, label `fuzz`, that runs it over its
# seed corpus (corpus/<name>/) and then for a fixed number of mutated inputs with a fixed seed.
# Harnesses of the scenes library's readers, then of the perception library's.
set(TANGLE_FUZZ_SCENES_HARNESSES ply pcd scene_spec sensor truth leao)
set(TANGLE_FUZZ_PERCEPTION_HARNESSES paper_params organized_params tubes)
# Inputs per harness in the CTest run: the seeds plus this many mutations, a few tens of
# seconds each on a 2-core machine (docs/fuzzing.md, "Measurements"). Raise it for a long run
# with tools/fuzz_long.sh instead.
set(TANGLE_FUZZ_CTEST_RUNS 20000 CACHE STRING "Mutated inputs per harness in the fuzz label")

# Coverage instrumentation where the parsers live; the harnesses link libFuzzer itself.
foreach(lib tangle_scenes tangle_perception)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()

add_custom_target(tangle_fuzzers)
foreach(name ${TANGLE_FUZZ_SCENES_HARNESSES} ${TANGLE_FUZZ_PERCEPTION_HARNESSES})
  set(target fuzz_${name})
  add_executable(${target} fuzz_${name}.cpp)
  if(name IN_LIST TANGLE_FUZZ_PERCEPTION_HARNESSES)
    target_link_libraries(${target} PRIVATE tangle::perception)
  else()
    target_link_libraries(${target} PRIVATE tangle::scenes)
  endif()
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  tangle_target_warnings(${target})
  add_dependencies(tangle_fuzzers ${target})
  add_test(NAME fuzz.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:${target}>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                   ${CMAKE_CURRENT_BINARY_DIR}/work/${name} ${TANGLE_FUZZ_CTEST_RUNS})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 600)
endforeach()
