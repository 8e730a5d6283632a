ddscara_add_gtest(planner_jet_test jet_test.cpp)
ddscara_add_gtest(planner_hermite_simpson_test hermite_simpson_test.cpp LIBS ddscara_planner)
ddscara_add_gtest(planner_planner_test planner_test.cpp collocation_trajectory_test.cpp LIBS ddscara_planner)
ddscara_add_gtest(planner_limits_test planner_limits_test.cpp LIBS ddscara_planner)
ddscara_add_gtest(planner_loss_time_front_test loss_time_front_test.cpp LIBS ddscara_planner)

# The interior-point iteration itself (a private header of src/planner).
ddscara_add_gtest(planner_interior_point_test interior_point_test.cpp LIBS ddscara_planner)
target_include_directories(planner_interior_point_test PRIVATE ${PROJECT_SOURCE_DIR}/src)

# The banded LDLᵀ and its MA27 protocol (private headers of src/planner).
ddscara_add_gtest(planner_band_ldlt_test band_ldlt_test.cpp LIBS ddscara_planner)
target_include_directories(planner_band_ldlt_test PRIVATE ${PROJECT_SOURCE_DIR}/src)

# The plan's inertia certificate: banded LDLᵀ verdict against MUMPS (a private header of src/planner).
ddscara_add_gtest(planner_kkt_certificate_test kkt_certificate_test.cpp LIBS ddscara_planner)
target_include_directories(planner_kkt_certificate_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
