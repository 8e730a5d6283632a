# An outside project builds against the *installed* ddscara: install this build tree into a temporary
# prefix, configure tests/consumer/project with find_package(ddscara CONFIG), build it and run it.
add_test(NAME consumer.find_package_installed_tree
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/work
                 -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/project -DGENERATOR=${CMAKE_GENERATOR}
                 -DDATA_DIR=${PROJECT_SOURCE_DIR}/data "-DSANITIZE=${DDSCARA_SANITIZE}"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(consumer.find_package_installed_tree PROPERTIES LABELS "unit;install" TIMEOUT 600)
