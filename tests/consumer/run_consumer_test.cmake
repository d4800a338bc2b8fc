# Installs the build tree into WORK_DIR/prefix, then configures, builds and runs the consumer;
# then moves the prefix and runs the installed program from there. With BUILD_TREE, only
# configures, builds and runs the consumer against the build tree.
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message("${out}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${err}")
  endif()
endfunction()
# BUILD_TREE: against the build folder itself (its nyqvolConfig.cmake), nothing installed.
if(BUILD_TREE)
  run(${CMAKE_COMMAND} -S "${CONSUMER_SOURCE_DIR}" -B "${WORK_DIR}/build" -G "${GENERATOR}"
      -DCMAKE_BUILD_TYPE=Release "-Dnyqvol_DIR=${NYQVOL_BUILD_DIR}" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
  run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
  run("${WORK_DIR}/build/consumer")
  return()
endif()
run(${CMAKE_COMMAND} --install "${NYQVOL_BUILD_DIR}" --prefix "${WORK_DIR}/prefix")
run(${CMAKE_COMMAND} -S "${CONSUMER_SOURCE_DIR}" -B "${WORK_DIR}/build" -G "${GENERATOR}"
    -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix")
run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
run("${WORK_DIR}/build/consumer")

# The install prefix works wherever it is moved: the programs find libnyqvol by their relative run
# path and the library finds its presets in share/nyqvol beside it (no absolute path is built in).
file(RENAME "${WORK_DIR}/prefix" "${WORK_DIR}/moved")
file(GLOB hipip "${WORK_DIR}/moved/share/nyqvol/hipip_*.raw")
set(clean_env ${CMAKE_COMMAND} -E env --unset=NYQVOL_DATA_DIR --unset=LD_LIBRARY_PATH)
run(${clean_env} "${WORK_DIR}/moved/bin/nyqvol" --version)
run(${clean_env} "${WORK_DIR}/moved/bin/nyqvol" render "${hipip}" --size 16x16 --quiet
    --out "${WORK_DIR}/moved.png")
if(NOT EXISTS "${WORK_DIR}/moved.png")
  message(FATAL_ERROR "the relocated nyqvol render wrote no image")
endif()
# A .jpg goes through OpenImageIO in libnyqvol_oiio.so, which the moved libnyqvol finds beside itself.
run(${clean_env} "${WORK_DIR}/moved/bin/nyqvol" render "${hipip}" --size 16x16 --quiet
    --out "${WORK_DIR}/moved.jpg")
if(NOT EXISTS "${WORK_DIR}/moved.jpg")
  message(FATAL_ERROR "the relocated nyqvol render wrote no .jpg (libnyqvol_oiio.so not installed beside libnyqvol?)")
endif()

# The Python package, installed into the prefix, imports and renders from the moved prefix too
# (the extension finds libnyqvol by its relative run path).
if(PYTHON_EXECUTABLE)
  get_filename_component(here "${CMAKE_CURRENT_LIST_FILE}" DIRECTORY)
  run(${clean_env} --unset=PYTHONPATH "PYTHONPATH=${WORK_DIR}/moved/${PYTHON_INSTALL_DIR}" "${PYTHON_EXECUTABLE}"
      "${here}/python_consumer.py" "${WORK_DIR}/moved/")
endif()
