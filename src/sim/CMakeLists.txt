# ddscara::sim: plant simulator (SUNDIALS CVODE, linked PRIVATE), closed-loop runner, frequency response.
add_library(ddscara_sim STATIC plant.cpp plant_config.cpp closed_loop.cpp servo_linear_model.cpp frequency_response.cpp stability.cpp filter_tuner.cpp)
add_library(ddscara::sim ALIAS ddscara_sim)
target_link_libraries(ddscara_sim PUBLIC ddscara_core PRIVATE SUNDIALS::cvode SUNDIALS::arkode $<BUILD_INTERFACE:ddscara_warnings>)
target_compile_features(ddscara_sim PUBLIC cxx_std_20)
set_target_properties(ddscara_sim PROPERTIES EXPORT_NAME sim)
