cmake_minimum_required(VERSION 3.25)
project(ddscara_consumer LANGUAGES CXX)
find_package(ddscara 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
# ddscara::io: a firmware-simulator user loads the servo file the Python tools write.
target_link_libraries(consumer PRIVATE ddscara::core ddscara::io)
target_compile_definitions(consumer PRIVATE DDSCARA_DATA_DIR="${DDSCARA_DATA_DIR}")
