# ddscara::planner: Hermite-Simpson direct collocation solved by Ipopt (PkgConfig::IPOPT, PRIVATE).
add_library(ddscara_planner STATIC hermite_simpson.cpp planner.cpp)
add_library(ddscara::planner ALIAS ddscara_planner)
target_link_libraries(ddscara_planner PUBLIC ddscara_core PRIVATE PkgConfig::IPOPT $<BUILD_INTERFACE:ddscara_warnings>)
target_compile_features(ddscara_planner PUBLIC cxx_std_20)
set_target_properties(ddscara_planner PROPERTIES EXPORT_NAME planner)
