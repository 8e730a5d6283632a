# ddscara::planner: Hermite-Simpson direct collocation solved by Ipopt (PkgConfig::IPOPT, PRIVATE).
# Sources (see docs/planner.md "Source layout"): hermite_simpson (transcription), ipopt_solver (TNLP +
# options), newton_kkt + interior_point + kkt_linear_algebra (fast path), plan_result (assembly, certificate), planner
# (the solve driver), plan_options, plan_functions, planner_detail (shared helpers).
# Sequential MUMPS (the library Ipopt uses) is also called directly for the KKT inertia certificate
# (kkt_linear_algebra.cpp); the Newton-KKT steps use our own banded LU. band_ldlt + ma27_band: our banded LDLᵀ
# behind Ipopt's MA27 hook (PlanOptions::linear_solver = "band").
find_path(DDSCARA_MUMPS_INCLUDE_DIR dmumps_c.h PATH_SUFFIXES mumps_seq REQUIRED)
find_path(DDSCARA_MUMPS_SEQ_MPI_DIR mpi.h PATHS /usr/include/mumps_seq NO_DEFAULT_PATH)
find_library(DDSCARA_DMUMPS_SEQ_LIB dmumps_seq REQUIRED)
add_library(ddscara_planner STATIC hermite_simpson.cpp loss_time_front.cpp planner.cpp plan_options.cpp plan_functions.cpp plan_result.cpp
            ipopt_solver.cpp newton_kkt.cpp interior_point.cpp kkt_linear_algebra.cpp planner_detail.cpp band_ldlt.cpp ma27_band.cpp)
add_library(ddscara::planner ALIAS ddscara_planner)
target_include_directories(ddscara_planner PRIVATE ${DDSCARA_MUMPS_INCLUDE_DIR})
if(DDSCARA_MUMPS_SEQ_MPI_DIR)
  target_include_directories(ddscara_planner PRIVATE ${DDSCARA_MUMPS_SEQ_MPI_DIR})
endif()
target_link_libraries(ddscara_planner PUBLIC ddscara_core PRIVATE PkgConfig::IPOPT ${DDSCARA_DMUMPS_SEQ_LIB}
                      $<BUILD_INTERFACE:ddscara_warnings>)
target_compile_features(ddscara_planner PUBLIC cxx_std_20)
set_target_properties(ddscara_planner PROPERTIES EXPORT_NAME planner)
