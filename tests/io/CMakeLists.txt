# Servo and plant files (ddscara::io): round trips of data/*.toml, every field, error messages.
set(_io_test_libs ddscara_io)
set(_io_test_defs DDSCARA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET ddscara_sim)  # PlantConfig::paper_default / validate live in ddscara::sim
  list(APPEND _io_test_libs ddscara_sim)
  list(APPEND _io_test_defs DDSCARA_TEST_HAVE_SIM=1)
endif()
ddscara_add_gtest(io_tests config_file_test.cpp LIBS ${_io_test_libs})
target_compile_definitions(io_tests PRIVATE ${_io_test_defs})
# The private reader (src/io/config_toml.hpp) is tested directly too.
target_include_directories(io_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(io_tests PRIVATE tomlplusplus::tomlplusplus)
