# The Python module `nyqvol` (issue 18): pybind11 bindings (_nyqvol) under a pure-Python package
# (nyqvol/__init__.py). Built into ${CMAKE_BINARY_DIR}/python, so that
# PYTHONPATH=build/python python3 -c "import nyqvol" works from the build tree; installed into
# ${NYQVOL_PYTHON_INSTALL_DIR} under the prefix.

pybind11_add_module(_nyqvol MODULE src/module.cpp src/arrays.cpp)
target_link_libraries(_nyqvol PRIVATE nyqvol nyqvol_warnings)
add_dependencies(_nyqvol nyqvol_plugins)  # the readers and writers libnyqvol opens (src/plugins/)
set(nyqvol_python_dir ${CMAKE_BINARY_DIR}/python/nyqvol)
set_target_properties(_nyqvol PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${nyqvol_python_dir})

# The package's Python files beside the extension, copied again whenever they change.
set(nyqvol_python_sources nyqvol/__init__.py)
foreach(f ${nyqvol_python_sources})
  configure_file(${f} ${CMAKE_BINARY_DIR}/python/${f} COPYONLY)
endforeach()

if(NYQVOL_INSTALL)
  set(NYQVOL_PYTHON_INSTALL_DIR
      "${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages"
      CACHE STRING "Where the nyqvol Python package is installed, relative to the prefix")
  # The extension finds libnyqvol in the prefix's library folder, wherever the prefix is moved.
  file(RELATIVE_PATH nyqvol_py_to_lib "${CMAKE_INSTALL_PREFIX}/${NYQVOL_PYTHON_INSTALL_DIR}/nyqvol"
       "${CMAKE_INSTALL_FULL_LIBDIR}")
  set_target_properties(_nyqvol PROPERTIES INSTALL_RPATH "$ORIGIN/${nyqvol_py_to_lib}")
  install(TARGETS _nyqvol LIBRARY DESTINATION ${NYQVOL_PYTHON_INSTALL_DIR}/nyqvol)
  install(FILES ${nyqvol_python_sources} DESTINATION ${NYQVOL_PYTHON_INSTALL_DIR}/nyqvol)
endif()
