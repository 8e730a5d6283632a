ddscara_add_gtest(core_tests dynamics_test.cpp LIBS ddscara_io)
