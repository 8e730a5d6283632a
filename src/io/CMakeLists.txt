# ddscara::io: robot, servo and plant files in TOML (toml++ is private: the headers do not include it).
add_library(ddscara_io STATIC robot_file.cpp config_toml.cpp servo_file.cpp plant_file.cpp)
add_library(ddscara::io ALIAS ddscara_io)
target_link_libraries(ddscara_io PUBLIC ddscara_core PRIVATE tomlplusplus::tomlplusplus
                      $<BUILD_INTERFACE:ddscara_warnings>)
set_target_properties(ddscara_io PROPERTIES EXPORT_NAME io)
