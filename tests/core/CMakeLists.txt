ddscara_add_gtest(core_tests dynamics_test.cpp kinematics_test.cpp scurve_test.cpp scurve_smooth_test.cpp copper_loss_test.cpp
                  robot_params_test.cpp validation_test.cpp LIBS ddscara_io)
