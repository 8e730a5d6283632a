# Servo core tests (header-only), one file per block: filters, posture schedules, filter bank, encoder, velocity
# loop, current loop, protections, configuration, and the composed two-axis servo.
ddscara_add_gtest(servo_tests biquad_test.cpp posture_schedule_test.cpp filter_bank_test.cpp encoder_test.cpp
                  velocity_loop_test.cpp current_loop_test.cpp servo_protection_test.cpp servo_config_test.cpp
                  servo_test.cpp)
# Compliance-aware feedforward (elastic_feedforward.hpp) and its servo wiring; its own executable because it
# installs the counting allocator of support/alloc_counter.hpp.
ddscara_add_gtest(elastic_ff_tests elastic_feedforward_test.cpp)
# The online payload estimate (payload_estimator.hpp) and its servo wiring; its own executable for the same reason.
ddscara_add_gtest(payload_estimator_tests payload_estimator_test.cpp)
