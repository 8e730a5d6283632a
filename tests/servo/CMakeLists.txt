# Servo core tests (header-only: filters, posture schedules, filter bank, two-axis servo).
ddscara_add_gtest(servo_tests biquad_test.cpp posture_schedule_test.cpp filter_bank_test.cpp servo_test.cpp
                  servo_protection_test.cpp)
