ddscara_add_gtest(sim_tests plant_test.cpp closed_loop_test.cpp frequency_response_test.cpp sim_reliability_test.cpp
                  servo_config_analysis_test.cpp fixed_step_test.cpp LIBS ddscara_sim)
