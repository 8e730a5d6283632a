# The extension module ddscara._ddscara: one source per component (<component>_py.cpp), each
# defining `void define_<component>(pybind11::module_&)`, called from module.cpp.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
if(NOT pybind11_DIR)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                  OUTPUT_VARIABLE pybind11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
find_package(pybind11 2.10 CONFIG REQUIRED)

set(DDSCARA_PY_SOURCES module.cpp core_py.cpp servo_py.cpp)
set(DDSCARA_PY_LIBS ddscara_core ddscara_io)
set(DDSCARA_PY_DEFS DDSCARA_PY_HAVE_SERVO=1)
# The compiled components only when their library is built (DDSCARA_WITH_IPOPT / DDSCARA_WITH_SUNDIALS).
foreach(component planner sim)
  if(TARGET ddscara_${component})
    list(APPEND DDSCARA_PY_SOURCES ${component}_py.cpp)
    string(TOUPPER ${component} C)
    list(APPEND DDSCARA_PY_DEFS DDSCARA_PY_HAVE_${C}=1)
    list(APPEND DDSCARA_PY_LIBS ddscara_${component})
  endif()
endforeach()

pybind11_add_module(_ddscara ${DDSCARA_PY_SOURCES})
target_link_libraries(_ddscara PRIVATE ${DDSCARA_PY_LIBS} ddscara_warnings)
target_compile_definitions(_ddscara PRIVATE ${DDSCARA_PY_DEFS} DDSCARA_VERSION="${PROJECT_VERSION}")
# Plain CMake builds put the module in <build>/python/ddscara_ext; ddscara/__init__.py picks it up
# from DDSCARA_EXT_DIR (developer workflow, see tools/check). Wheels install it into the package.
set_target_properties(_ddscara PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/ddscara_ext)
install(TARGETS _ddscara LIBRARY DESTINATION ddscara COMPONENT python)
