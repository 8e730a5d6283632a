# Planner benchmarks (label bench): the Table-2 task at N = 25, 50, 100, 200, cold and warm, and the
# side-by-side CasADi timing of the same transcription (Python, needs the extension module + casadi).
ddscara_add_benchmark(planner_bench planner_bench.cpp LIBS ddscara_planner)
set_tests_properties(planner_bench PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1")
if(DDSCARA_BUILD_PYTHON AND Python_EXECUTABLE)
  add_test(NAME planner_casadi_bench
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/casadi_bench.py --out ${CMAKE_BINARY_DIR}/bench/planner_casadi_bench.json)
  set_tests_properties(planner_casadi_bench PROPERTIES LABELS bench TIMEOUT 300 SKIP_RETURN_CODE 77
    ENVIRONMENT "OPENBLAS_NUM_THREADS=1;DDSCARA_EXT_DIR=${CMAKE_BINARY_DIR}/python/ddscara_ext;PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${PROJECT_SOURCE_DIR}/tests/python")
endif()
if(DDSCARA_BUILD_PYTHON AND Python_EXECUTABLE)
  add_test(NAME planner_figures
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/planner_figures.py --out ${CMAKE_BINARY_DIR}/bench/planner_figures.json
                   --plot ${CMAKE_BINARY_DIR}/bench)
  set_tests_properties(planner_figures PROPERTIES LABELS bench TIMEOUT 300
    ENVIRONMENT "OPENBLAS_NUM_THREADS=1;DDSCARA_EXT_DIR=${CMAKE_BINARY_DIR}/python/ddscara_ext;PYTHONPATH=${PROJECT_SOURCE_DIR}/python")
endif()
# Random-move set against CasADi (fast-path share, time ratios, objective gaps; issue 14) and the
# warm re-solve from Python through a reusable dd.Planner.
if(DDSCARA_BUILD_PYTHON AND Python_EXECUTABLE)
  add_test(NAME planner_random_moves_bench
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/random_moves_bench.py --out ${CMAKE_BINARY_DIR}/bench/planner_random_moves.json)
  set_tests_properties(planner_random_moves_bench PROPERTIES LABELS bench TIMEOUT 600 SKIP_RETURN_CODE 77
    ENVIRONMENT "OPENBLAS_NUM_THREADS=1;DDSCARA_EXT_DIR=${CMAKE_BINARY_DIR}/python/ddscara_ext;PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${PROJECT_SOURCE_DIR}/tests/python")
  add_test(NAME planner_limits_bench
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/limits_bench.py --out ${CMAKE_BINARY_DIR}/bench/planner_limits.json)
  set_tests_properties(planner_limits_bench PROPERTIES LABELS bench TIMEOUT 600
    ENVIRONMENT "OPENBLAS_NUM_THREADS=1;DDSCARA_EXT_DIR=${CMAKE_BINARY_DIR}/python/ddscara_ext;PYTHONPATH=${PROJECT_SOURCE_DIR}/python")
  add_test(NAME planner_warm_python_bench
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/warm_python_bench.py --out ${CMAKE_BINARY_DIR}/bench/planner_warm_python.json)
  set_tests_properties(planner_warm_python_bench PROPERTIES LABELS bench TIMEOUT 300
    ENVIRONMENT "OPENBLAS_NUM_THREADS=1;DDSCARA_EXT_DIR=${CMAKE_BINARY_DIR}/python/ddscara_ext;PYTHONPATH=${PROJECT_SOURCE_DIR}/python")
endif()
# Not a ctest: the start study behind docs/planner.md, "Why the total stays above 1/3" (start_study.py runs it).
add_executable(planner_start_study start_study.cpp)
target_include_directories(planner_start_study PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(planner_start_study PRIVATE ddscara_planner ddscara_warnings)
