find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

# ddscara_add_gtest(<name> <sources...> [LIBS <targets...>]): one GoogleTest executable, one ctest
# test per TEST() (label `unit`).
function(ddscara_add_gtest name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ddscara_core ${ARG_LIBS} GTest::gtest GTest::gtest_main ddscara_warnings)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
endfunction()

# ddscara_add_benchmark(<name> <sources...> [LIBS <targets...>]): a Google Benchmark executable run
# by ctest with label `bench`; results go to <build>/bench/<name>.json.
function(ddscara_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ddscara_core ${ARG_LIBS} benchmark::benchmark ddscara_warnings)
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  add_test(NAME ${name} COMMAND ${name} --benchmark_min_time=0.2
           --benchmark_out=${CMAKE_BINARY_DIR}/bench/${name}.json --benchmark_out_format=json)
  set_tests_properties(${name} PROPERTIES LABELS bench)
endfunction()

if(DDSCARA_BUILD_TESTS)
  add_subdirectory(core)
  add_subdirectory(io)
  add_subdirectory(consumer)
  # Component test folders; the compiled ones only when their library is built (DDSCARA_WITH_*).
  add_subdirectory(servo)
  foreach(component planner sim)
    if(TARGET ddscara_${component})
      add_subdirectory(${component})
    endif()
  endforeach()
endif()
if(DDSCARA_BUILD_BENCHMARKS)
  find_package(benchmark 1.7 REQUIRED CONFIG)
  add_subdirectory(bench/core)
  add_subdirectory(bench/servo)
  foreach(component planner sim)
    if(TARGET ddscara_${component})
      add_subdirectory(bench/${component})
    endif()
  endforeach()
endif()
