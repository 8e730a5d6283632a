ddscara_add_benchmark(core_bench core_bench.cpp)

# The core against Pinocchio on the same arm (one binary; agreement checked before timing). Pinocchio's
# headers come from the `pin` wheel in the Python environment (site-packages/cmeel.prefix, with Boost),
# Eigen is the one the project uses. Skipped with a message when the wheel is not installed.
set(_ddscara_pin_prefix "")
if(Python_EXECUTABLE)
  get_filename_component(_ddscara_py_bin "${Python_EXECUTABLE}" DIRECTORY)
  file(GLOB _ddscara_pin_candidates "${_ddscara_py_bin}/../lib/python3*/site-packages/cmeel.prefix")
  foreach(_c IN LISTS _ddscara_pin_candidates)
    if(EXISTS "${_c}/include/pinocchio/algorithm/rnea.hpp")
      set(_ddscara_pin_prefix "${_c}")
    endif()
  endforeach()
endif()
if(_ddscara_pin_prefix)
  ddscara_add_benchmark(pinocchio_bench pinocchio_bench.cpp)
  target_include_directories(pinocchio_bench SYSTEM PRIVATE "${_ddscara_pin_prefix}/include")
  target_compile_definitions(pinocchio_bench PRIVATE BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
                             BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
  message(STATUS "pinocchio_bench: Pinocchio headers from ${_ddscara_pin_prefix}")
else()
  message(STATUS "pinocchio_bench: skipped (no `pin` wheel with headers next to Python_EXECUTABLE)")
endif()
