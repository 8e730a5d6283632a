cmake_minimum_required(VERSION 3.25)
project(ddscara VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Motion-control core for direct-drive SCARA arms")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # static libs are linked into the Python module
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DDSCARA_BUILD_TESTS "Build the C++ tests" ON)
option(DDSCARA_BUILD_BENCHMARKS "Build the Google Benchmark targets (ctest label bench)" OFF)
option(DDSCARA_BUILD_PYTHON "Build the pybind11 module _ddscara" OFF)
option(DDSCARA_WITH_IPOPT "Build ddscara::planner (needs Ipopt)" ON)
option(DDSCARA_WITH_SUNDIALS "Build ddscara::sim (needs SUNDIALS)" ON)
set(DDSCARA_SANITIZE "" CACHE STRING "Sanitizers for this project's targets, e.g. address,undefined")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(tomlplusplus 3 REQUIRED CONFIG)

# Warnings and sanitizers for this project's own targets only.
add_library(ddscara_warnings INTERFACE)
target_compile_options(ddscara_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow)
if(DDSCARA_SANITIZE)
  target_compile_options(ddscara_warnings INTERFACE -fsanitize=${DDSCARA_SANITIZE} -fno-omit-frame-pointer
                                                    -fno-sanitize-recover=all)
  target_link_options(ddscara_warnings INTERFACE -fsanitize=${DDSCARA_SANITIZE})
endif()

# ---- ddscara::core: header-only real-time core (Eigen only) -----------------------------------
add_library(ddscara_core INTERFACE)
add_library(ddscara::core ALIAS ddscara_core)
target_include_directories(ddscara_core INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(ddscara_core INTERFACE Eigen3::Eigen)
target_compile_features(ddscara_core INTERFACE cxx_std_20)
set_target_properties(ddscara_core PROPERTIES EXPORT_NAME core)

# ---- ddscara::io: robot files in TOML ---------------------------------------------------------
add_subdirectory(src/io)

# ---- compiled libraries that need Ipopt / SUNDIALS ---------------------------------------------
if(DDSCARA_WITH_IPOPT)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt>=3.11)
  add_subdirectory(src/planner)
endif()
if(DDSCARA_WITH_SUNDIALS)
  find_package(SUNDIALS 6.4 REQUIRED CONFIG COMPONENTS cvode arkode nvecserial)
  add_subdirectory(src/sim)
endif()

# ---- tests and benchmarks ----------------------------------------------------------------------
if(DDSCARA_BUILD_TESTS OR DDSCARA_BUILD_BENCHMARKS)
  include(CTest)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- Python module -----------------------------------------------------------------------------
if(DDSCARA_BUILD_PYTHON)
  add_subdirectory(bindings/python)
endif()

# ---- install + exported package ----------------------------------------------------------------
if(NOT SKBUILD)
  install(DIRECTORY include/ddscara DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set(DDSCARA_EXPORTED ddscara_core ddscara_io)
  foreach(t ddscara_planner ddscara_sim)
    if(TARGET ${t})
      list(APPEND DDSCARA_EXPORTED ${t})
    endif()
  endforeach()
  install(TARGETS ${DDSCARA_EXPORTED} EXPORT ddscara-targets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT ddscara-targets NAMESPACE ddscara:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ddscara)
  configure_package_config_file(cmake/ddscaraConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/ddscaraConfig.cmake
                                INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ddscara)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ddscaraConfigVersion.cmake
                                   COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ddscaraConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/ddscaraConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ddscara)
endif()
