include(Catch)

add_library(nyqvol_test_main OBJECT test_main.cpp)
target_link_libraries(nyqvol_test_main PUBLIC Catch2::Catch2)

# One program per test file (tests/<part>/ mirrors include/nyqvol/<part>/, shared helpers in
# tests/support/); every TEST_CASE is its own ctest entry.
# Labels: "unit" for the default run, "cli" for tests that run the nyqvol program,
# "bench" for benchmarks (excluded by the README's test command: ctest -LE bench).
function(nyqvol_add_test name)
  cmake_parse_arguments(ARG "INTERNAL" "LABEL;SOURCE" "" ${ARGN})
  if(NOT ARG_LABEL)
    set(ARG_LABEL unit)
  endif()
  if(NOT ARG_SOURCE)
    set(ARG_SOURCE ${name}.cpp)
  endif()
  add_executable(${name} ${ARG_SOURCE})
  # INTERNAL: the test reaches the library's internals (src/ headers, functions libnyqvol does not
  # export), so it links the static nyqvol_internal of the same objects instead (src/CMakeLists.txt).
  if(ARG_INTERNAL)
    set(library nyqvol_internal)
  else()
    set(library nyqvol::nyqvol)
  endif()
  target_link_libraries(${name} PRIVATE ${library} nyqvol_test_main Catch2::Catch2
                        nlohmann_json::nlohmann_json nyqvol_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # "support/..." helpers
  if(TARGET nyqvol_plugins)
    add_dependencies(${name} nyqvol_plugins)  # the readers and writers libnyqvol opens (src/plugins/)
  endif()
  target_compile_definitions(${name} PRIVATE
    NYQVOL_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    NYQVOL_TEST_TMP_DIR="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    NYQVOL_BENCH_OUT_DIR="${PROJECT_BINARY_DIR}/bench"
    NYQVOL_CLI_PATH="$<TARGET_FILE:nyqvol_cli>")
  # --warn NoTests: a ctest entry whose filter matches no test case fails instead of passing
  # with nothing run (catch_discover_tests splits a test name at ';', so such names are banned).
  catch_discover_tests(${name} EXTRA_ARGS --warn NoTests PROPERTIES LABELS ${ARG_LABEL}
                       ENVIRONMENT "NYQVOL_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
endfunction()
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)

nyqvol_add_test(io_test SOURCE core/io_test.cpp)
# Links the shared libnyqvol alone, so what it maps of the plugins' libraries libnyqvol opened.
nyqvol_add_test(plugin_test SOURCE core/plugin_test.cpp)
add_dependencies(plugin_test nyqvol_cli)
nyqvol_add_test(mapped_file_test SOURCE core/mapped_file_test.cpp)
nyqvol_add_test(image_test SOURCE core/image_test.cpp)
nyqvol_add_test(numeric_test SOURCE core/numeric_test.cpp)
nyqvol_add_test(geometry_test SOURCE core/geometry_test.cpp)
nyqvol_add_test(file_identity_test SOURCE core/file_identity_test.cpp)
nyqvol_add_test(memory_test SOURCE core/memory_test.cpp)
nyqvol_add_test(data_directory_test SOURCE core/data_directory_test.cpp)
nyqvol_add_test(colormap_test SOURCE output/colormap_test.cpp)
nyqvol_add_test(image_io_test SOURCE output/image_io_test.cpp)
nyqvol_add_test(camera_test SOURCE render/camera_test.cpp)
nyqvol_add_test(volume_analysis_test SOURCE render/volume_analysis_test.cpp)
nyqvol_add_test(transfer_function_test SOURCE theory/transfer_function_test.cpp)
nyqvol_add_test(transfer_function_2d_test SOURCE theory/transfer_function_2d_test.cpp)
nyqvol_add_test(volume_test SOURCE data/volume_test.cpp)
nyqvol_add_test(nifti_io_test SOURCE data/nifti_io_test.cpp)
# Writes its fixtures with libnifti's own writer.
target_link_libraries(nifti_io_test PRIVATE ${NYQVOL_NIFTI_LIBRARIES})
target_include_directories(nifti_io_test SYSTEM PRIVATE ${NYQVOL_NIFTI_INCLUDE_DIR})
add_dependencies(nifti_io_test nyqvol_cli)  # one case runs nyqvol info --frame
nyqvol_add_test(vdb_grid_class_test SOURCE data/vdb_grid_class_test.cpp)
nyqvol_add_test(tiff_stack_test SOURCE data/tiff_stack_test.cpp)
target_link_libraries(tiff_stack_test PRIVATE OpenImageIO::OpenImageIO)  # writes its fixtures
nyqvol_add_test(nrrd_io_test SOURCE data/nrrd_io_test.cpp)
# Writes its fixtures with Teem's own nrrdSave.
target_link_libraries(nrrd_io_test PRIVATE ${NYQVOL_TEEM_LIBRARY})
target_include_directories(nrrd_io_test SYSTEM PRIVATE ${NYQVOL_TEEM_INCLUDE_DIR})
nyqvol_add_test(metaimage_io_test SOURCE data/metaimage_io_test.cpp)
target_link_libraries(metaimage_io_test PRIVATE ZLIB::ZLIB)  # compresses its fixtures
nyqvol_add_test(vdb_grid_test SOURCE data/vdb_grid_test.cpp)
nyqvol_add_test(dicom_io_test SOURCE data/dicom_io_test.cpp)
# Writes its own series with GDCM (the library links GDCM privately).
target_link_libraries(dicom_io_test PRIVATE gdcmMSFF)
nyqvol_add_test(sampler_test SOURCE data/sampler_test.cpp)
nyqvol_add_test(borrowed_volume_test SOURCE data/borrowed_volume_test.cpp)
nyqvol_add_test(mapped_volume_test SOURCE data/mapped_volume_test.cpp INTERNAL)
nyqvol_add_test(sort_last_test SOURCE render/sort_last_test.cpp)
target_include_directories(mapped_volume_test PRIVATE ${PROJECT_SOURCE_DIR}/src)  # the chunked view's internals
nyqvol_add_test(cell_cache_test SOURCE render/cell_cache_test.cpp INTERNAL)
target_include_directories(cell_cache_test PRIVATE ${PROJECT_SOURCE_DIR}/src)  # the cache file's internals
nyqvol_add_test(bandwidth_test SOURCE theory/bandwidth_test.cpp)
nyqvol_add_test(max_filter_test SOURCE data/max_filter_test.cpp)
nyqvol_add_test(nyquist_test SOURCE theory/nyquist_test.cpp)
nyqvol_add_test(preintegration_test SOURCE theory/preintegration_test.cpp)
nyqvol_add_test(spectrum_test SOURCE theory/spectrum_test.cpp)
nyqvol_add_test(local_bandwidth_test SOURCE theory/local_bandwidth_test.cpp)
nyqvol_add_test(shading_bandwidth_test SOURCE theory/shading_bandwidth_test.cpp)
nyqvol_add_test(presets_test SOURCE theory/presets_test.cpp)
nyqvol_add_test(metrics_test SOURCE evaluation/metrics_test.cpp)
nyqvol_add_test(plot_test SOURCE output/plot_test.cpp)
nyqvol_add_test(stats_file_test SOURCE output/stats_file_test.cpp)
nyqvol_add_test(stats_json_test SOURCE output/stats_json_test.cpp)
nyqvol_add_test(info_json_test SOURCE output/info_json_test.cpp)
nyqvol_add_test(report_folder_test SOURCE output/report_folder_test.cpp)
nyqvol_add_test(empty_space_test SOURCE render/empty_space_test.cpp)
nyqvol_add_test(native_storage_test SOURCE render/native_storage_test.cpp)
nyqvol_add_test(packet_test SOURCE render/packet_test.cpp)
nyqvol_add_test(evaluation_test SOURCE evaluation/evaluation_test.cpp)
nyqvol_add_test(ray_caster_test SOURCE render/ray_caster_test.cpp INTERNAL)
target_include_directories(ray_caster_test PRIVATE ${PROJECT_SOURCE_DIR}/src)  # the chunked copy's internals
nyqvol_add_test(fast_march_test SOURCE render/fast_march_test.cpp INTERNAL)
# It tests the render part's internal headers (cell walk, lattice, tables) against brute force.
target_include_directories(fast_march_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
nyqvol_add_test(chunked_grid_test SOURCE render/chunked_grid_test.cpp INTERNAL)
target_include_directories(chunked_grid_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
nyqvol_add_test(cell_steps_test SOURCE render/cell_steps_test.cpp INTERNAL)
nyqvol_add_test(adaptive_refinements_test SOURCE render/adaptive_refinements_test.cpp INTERNAL)
nyqvol_add_test(shading_test SOURCE render/shading_test.cpp)
nyqvol_add_test(shading_fade_test SOURCE render/shading_fade_test.cpp)
nyqvol_add_test(error_estimate_test SOURCE render/error_estimate_test.cpp INTERNAL)
target_include_directories(error_estimate_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
nyqvol_add_test(target_snr_test SOURCE render/target_snr_test.cpp INTERNAL)
target_include_directories(target_snr_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
add_dependencies(target_snr_test nyqvol_cli)  # one case runs nyqvol render --target-snr
nyqvol_add_test(sampling_summary_test SOURCE render/sampling_summary_test.cpp)
nyqvol_add_test(clip_test SOURCE render/clip_test.cpp)
nyqvol_add_test(shading_cells_test SOURCE render/shading_cells_test.cpp INTERNAL)
target_include_directories(shading_cells_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(cell_steps_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
nyqvol_add_test(cli_test SOURCE apps/cli_test.cpp LABEL cli)
nyqvol_add_test(stress_test SOURCE stress/stress_test.cpp LABEL stress)
# The interrupt handler is the CLI's (apps/nyqvol/signals.cpp); its unit test lives in the stress suite.
target_sources(stress_test PRIVATE ${PROJECT_SOURCE_DIR}/apps/nyqvol/signals.cpp)
add_dependencies(stress_test nyqvol_cli)
nyqvol_add_test(compare_bench LABEL bench SOURCE bench/compare_bench.cpp)
nyqvol_add_test(speed_bench LABEL bench SOURCE bench/speed_bench.cpp INTERNAL)
# It times the render part's internal marches (the chunked copy against the dense one).
target_include_directories(speed_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
add_dependencies(cli_test nyqvol_cli)
if(NYQVOL_MPI)
  nyqvol_add_test(cli_mpi_test SOURCE apps/cli_mpi_test.cpp LABEL cli)
  target_compile_definitions(cli_mpi_test PRIVATE NYQVOL_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(cli_mpi_test nyqvol_cli)
  # The exchange's benchmark is an MPI program (every rank runs main()), so ctest starts mpirun.
  add_executable(mpi_bench bench/mpi_bench.cpp)
  target_link_libraries(mpi_bench PRIVATE nyqvol_distributed nyqvol_warnings)
  target_compile_definitions(mpi_bench PRIVATE NYQVOL_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  add_test(NAME mpi_bench COMMAND ${MPIEXEC_EXECUTABLE} --oversubscribe -np 2 $<TARGET_FILE:mpi_bench>)
  set_tests_properties(mpi_bench PROPERTIES LABELS bench
                       ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
endif()
nyqvol_add_test(cli_dicom_test SOURCE apps/cli_dicom_test.cpp LABEL cli)
add_dependencies(cli_dicom_test nyqvol_cli)
# The hostile-user cases, one file per side: outputs (nothing lost), inputs (nothing misread),
# bounds (no unbounded work), files (every file of a multi-file input). They run the program.
foreach(t safety_output_test safety_input_test safety_bounds_test safety_files_test)
  nyqvol_add_test(${t} LABEL stress SOURCE stress/${t}.cpp)
  add_dependencies(${t} nyqvol_cli)
endforeach()
# Writes its own TIFF stack (OpenImageIO) and NIfTI pair (nifti1.h's header struct).
target_link_libraries(safety_files_test PRIVATE OpenImageIO::OpenImageIO)
target_include_directories(safety_files_test SYSTEM PRIVATE ${NYQVOL_NIFTI_INCLUDE_DIR})

# The installed package works for an outside program: install into the build tree, then
# configure, build and run tests/consumer against it with find_package(nyqvol).
if(NYQVOL_WITH_PYTHON AND NYQVOL_INSTALL)
  set(nyqvol_consumer_python -DPYTHON_EXECUTABLE=${Python3_EXECUTABLE} -DPYTHON_INSTALL_DIR=${NYQVOL_PYTHON_INSTALL_DIR})
endif()
add_test(NAME consumer_find_package
         COMMAND ${CMAKE_COMMAND}
           -DNYQVOL_BUILD_DIR=${PROJECT_BINARY_DIR}
           ${nyqvol_consumer_python}
           -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
           -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
           -DGENERATOR=${CMAKE_GENERATOR}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer_find_package PROPERTIES LABELS "package" TIMEOUT 600)
# The same consumer against this build folder, without installing (export(TARGETS) and the
# build tree's nyqvolConfig.cmake): find_package(nyqvol) with nyqvol_DIR set to it.
add_test(NAME consumer_find_package_build_tree
         COMMAND ${CMAKE_COMMAND}
           -DNYQVOL_BUILD_DIR=${PROJECT_BINARY_DIR}
           -DBUILD_TREE=ON
           -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
           -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_build_tree
           -DGENERATOR=${CMAKE_GENERATOR}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer_find_package_build_tree PROPERTIES LABELS "package" TIMEOUT 600)

# The shared library exports its public API (NYQVOL_API) and none of its internals.
if(BUILD_SHARED_LIBS AND CMAKE_NM)
  if(OpenVDB_MAJOR_VERSION LESS 11)
    set(nyqvol_chunk_readers ON)
  else()
    set(nyqvol_chunk_readers OFF)
  endif()
  add_test(NAME library_exports
           COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIBRARY=$<TARGET_FILE:nyqvol>
                   -DCHUNK_READERS=${nyqvol_chunk_readers} -P ${PROJECT_SOURCE_DIR}/cmake/check_library_exports.cmake)
  set_tests_properties(library_exports PROPERTIES LABELS "unit")
endif()

# The parts depend on each other one way only, and public headers include OpenVDB only where that
# is their job (cmake/check_include_directions.cmake; docs/architecture.md).
add_test(NAME include_directions
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/check_include_directions.cmake)
set_tests_properties(include_directions PROPERTIES LABELS "unit")

# Every relative link in the Markdown pages resolves inside the repository.
add_test(NAME docs_links COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/docs_links_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(docs_links PROPERTIES LABELS "unit")

# House rules of the sources: formatted as .clang-format says (skipped, visibly, without
# clang-format), and no function over 60 lines outside the SIMD packet kernels.
add_test(NAME source_format COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/format.sh --check)
set_tests_properties(source_format PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77)
# Debian's interpreter, which has the packages scripts/setup.sh installs (python3-websocket for the
# browser test), ahead of another python3 on PATH; as the top-level file does for the module.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME function_lengths COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/function_lengths.py)
  set_tests_properties(function_lengths PROPERTIES LABELS "unit")
endif()
# The viewer (`nyqvol view`): the cancellation it relies on, and its HTTP server driven from Python (tests/view/).
nyqvol_add_test(view_cancel_test SOURCE view/view_cancel_test.cpp)
if(Python3_Interpreter_FOUND)
  add_test(NAME view_server COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/view/view_server_test.py
                                    $<TARGET_FILE:nyqvol_cli> ${PROJECT_SOURCE_DIR}/data ${CMAKE_CURRENT_BINARY_DIR}/tmp)
  # The page in a headless chromium through the DevTools protocol; a skip (77) without chromium or python3-websocket.
  add_test(NAME view_browser COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/view/view_browser_test.py
                                     $<TARGET_FILE:nyqvol_cli> ${PROJECT_SOURCE_DIR}/data ${CMAKE_CURRENT_BINARY_DIR}/tmp)
  set_tests_properties(view_server view_browser PROPERTIES LABELS "cli" TIMEOUT 120
                       ENVIRONMENT "NYQVOL_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
  set_tests_properties(view_browser PROPERTIES SKIP_RETURN_CODE 77)
endif()

# The Python module's pytest suite (tests/python), one ctest entry per file, label "python" (in the
# default run). Needs Debian's python3-pytest beside the module's python3-numpy.
if(NYQVOL_WITH_PYTHON)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE nyqvol_no_pytest
                  OUTPUT_QUIET ERROR_QUIET)
  if(nyqvol_no_pytest)
    message(WARNING "nyqvol: pytest not found for ${Python3_EXECUTABLE}: the Python tests are not registered "
                    "(install python3-pytest)")
  else()
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp/python)
    file(GLOB nyqvol_python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
    foreach(file ${nyqvol_python_tests})
      get_filename_component(stem ${file} NAME_WE)
      add_test(NAME python_${stem}
               COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                       --basetemp=${CMAKE_CURRENT_BINARY_DIR}/tmp/python/${stem} ${file})
      set_tests_properties(python_${stem} PROPERTIES LABELS "python" TIMEOUT 900
          ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;NYQVOL_CLI_PATH=$<TARGET_FILE:nyqvol_cli>;NYQVOL_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
    endforeach()
  endif()
  # The README's example runs (small), when matplotlib is there.
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import matplotlib" RESULT_VARIABLE nyqvol_no_matplotlib
                  OUTPUT_QUIET ERROR_QUIET)
  if(NOT nyqvol_no_matplotlib)
    add_test(NAME python_example_render_numpy
             COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/render_numpy.py --size 48 --n 25
                     --out ${CMAKE_CURRENT_BINARY_DIR}/tmp/python/render_numpy.png)
    set_tests_properties(python_example_render_numpy PROPERTIES LABELS "python" TIMEOUT 600
        PASS_REGULAR_EXPRESSION "wrote .*render_numpy.png"
        ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;NYQVOL_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
  endif()
  # Start-up and footprint: the CLI's and the module's start, Volume(array) beside the same raw file
  # (tests/bench/startup_bench.py; 128^3 under NYQVOL_BENCH=small).
  add_test(NAME startup_bench COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bench/startup_bench.py)
  set_tests_properties(startup_bench PROPERTIES LABELS bench TIMEOUT 900
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;NYQVOL_CLI_PATH=$<TARGET_FILE:nyqvol_cli>;NYQVOL_DATA_DIR=${PROJECT_SOURCE_DIR}/data;NYQVOL_BENCH_OUT_DIR=${PROJECT_BINARY_DIR}/bench")
endif()
