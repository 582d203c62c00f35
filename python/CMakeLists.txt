# The Python module `driveby` (docs/python.md): the compiled extension
# driveby._driveby over the same apps/ code as the command line, and the pure
# Python package around it. Both land in <build>/python/driveby/, so
#   PYTHONPATH=<build>/python /usr/bin/python3 -c "import driveby"
# works from the build tree; `cmake --install` copies the package to
# DRIVEBY_PYTHON_INSTALL_DIR (relative to the prefix).
set(DRIVEBY_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/driveby)

pybind11_add_module(driveby_python MODULE src/module.cpp src/stats_bindings.cpp
                    src/results_bindings.cpp)
set_target_properties(driveby_python PROPERTIES
  OUTPUT_NAME _driveby
  LIBRARY_OUTPUT_DIRECTORY ${DRIVEBY_PYTHON_PACKAGE_DIR})
target_link_libraries(driveby_python PRIVATE driveby::app driveby_warnings)

# The pure-Python part, copied next to the extension whenever a file changes.
file(GLOB DRIVEBY_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/driveby/*.py)
set(copied "")
foreach(src ${DRIVEBY_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${DRIVEBY_PYTHON_PACKAGE_DIR}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${DRIVEBY_PYTHON_PACKAGE_DIR}/${name}
                     DEPENDS ${src} VERBATIM)
  list(APPEND copied ${DRIVEBY_PYTHON_PACKAGE_DIR}/${name})
endforeach()
add_custom_target(driveby_python_package ALL DEPENDS ${copied})
add_dependencies(driveby_python driveby_python_package)

# Where `cmake --install` puts the package, relative to CMAKE_INSTALL_PREFIX.
# Debian's interpreter looks in <prefix>/lib/python3.X/dist-packages for the
# default prefix /usr/local; others use site-packages.
if(Python_SITEARCH MATCHES "dist-packages")
  set(site dist-packages)
else()
  set(site site-packages)
endif()
set(DRIVEBY_PYTHON_INSTALL_DIR lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/${site}
    CACHE STRING "Install folder of the Python package, relative to CMAKE_INSTALL_PREFIX")
install(TARGETS driveby_python LIBRARY DESTINATION ${DRIVEBY_PYTHON_INSTALL_DIR}/driveby)
install(FILES ${DRIVEBY_PYTHON_SOURCES} DESTINATION ${DRIVEBY_PYTHON_INSTALL_DIR}/driveby)
message(STATUS "driveby: Python module for ${Python_EXECUTABLE} (${Python_VERSION}); installs into "
               "<prefix>/${DRIVEBY_PYTHON_INSTALL_DIR}")

if(DRIVEBY_BUILD_TESTS)
  # One ctest case per test file; run_pytest.py skips (exit 77) without pytest.
  file(GLOB DRIVEBY_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(test ${DRIVEBY_PYTHON_TESTS})
    get_filename_component(name ${test} NAME_WE)
    add_test(NAME Python.${name}
             COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/run_pytest.py ${test})
    set_tests_properties(Python.${name} PROPERTIES
      SKIP_RETURN_CODE 77 TIMEOUT 300
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;DRIVEBY_BINARY=$<TARGET_FILE:driveby>;DRIVEBY_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endforeach()

  # pip install --no-build-isolation of this checkout into a fresh venv,
  # reusing this build tree (pyproject.toml, python/backend), the suite run
  # from the venv, pip wheel, pip uninstall (docs/python.md).
  add_test(NAME Python.pip_install
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/pip_install.py ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR})
  set_tests_properties(Python.pip_install PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
  # The notebook, executed as a user would (Debian jupyter-nbconvert, python3-ipykernel).
  add_test(NAME Python.notebook_quickstart
           COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/run_notebook.py
                   ${PROJECT_SOURCE_DIR}/examples/python/quickstart.ipynb)
  set_tests_properties(Python.notebook_quickstart PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;DRIVEBY_BINARY=$<TARGET_FILE:driveby>;DRIVEBY_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
