# The library is compiled once, into nyqvol_objects; the shared nyqvol and the static
# nyqvol_internal are made of those objects (below).
add_library(nyqvol_objects OBJECT
  core/data_directory.cpp
  core/file_identity.cpp
  core/geometry.cpp
  core/image.cpp
  core/io.cpp
  core/isolated_process.cpp
  core/mapped_file.cpp
  core/memory.cpp
  core/numeric.cpp
  data/affine_volume.cpp
  data/format_names.cpp
  data/inflate_stream.cpp
  data/mapped_volume.cpp
  data/max_filter.cpp
  data/metaimage_io.cpp
  data/openvdb_chunks.cpp
  data/sampler.cpp
  data/volume.cpp
  data/volume_io.cpp
  evaluation/evaluation.cpp
  evaluation/report.cpp
  evaluation/metrics.cpp
  output/colormap.cpp
  output/image_io.cpp
  output/info_json.cpp
  output/plot.cpp
  output/report_folder.cpp
  output/stats_file.cpp
  output/stats_json.cpp
  plugins/plugin_loader.cpp
  plugins/plugin_readers.cpp
  render/camera/camera.cpp
  render/derived/cell_cache.cpp
  render/derived/chunked_grid.cpp
  render/derived/derived_data.cpp
  render/derived/empty_space.cpp
  render/derived/fast_tables.cpp
  render/derived/shading_gradient.cpp
  render/distributed/sort_last.cpp
  render/integrate/fast/fast_march.cpp
  render/integrate/packets/fast_packets.cpp
  render/integrate/packets/packet_kernel_sse2.cpp
  render/integrate/packets/packet_kernel_avx2.cpp
  render/integrate/packets/packet_kernel_avx512.cpp
  render/plan/cell_bounds.cpp
  render/plan/error_estimate.cpp
  render/plan/plan.cpp
  render/plan/render_plan.cpp
  render/plan/render_options.cpp
  render/plan/sampling_summary.cpp
  render/plan/target_snr.cpp
  render/plan/work_bound.cpp
  render/shading/shading.cpp
  render/shading/shading_cells.cpp
  render/tiles/ray_caster.cpp
  theory/bandwidth.cpp
  theory/local_bandwidth.cpp
  theory/shading_bandwidth.cpp
  theory/nyquist.cpp
  theory/preintegration.cpp
  theory/spectrum.cpp
  theory/transfer_function.cpp
  theory/presets.cpp
  theory/transfer_function_2d.cpp
  theory/transfer_function_2d_bandwidth.cpp
)
# The ray-packet kernels (render/integrate/packets/packet_kernel.h): one file per instruction set,
# each built for it and run only where the CPU has it (fast_packets.cpp), so one binary serves
# every x86-64 CPU.
# No fused multiply-add in them or in the scalar loop they mirror: the image is the same bit for
# bit whichever runs.
set_source_files_properties(render/integrate/fast/fast_march.cpp render/integrate/packets/fast_packets.cpp
                            render/integrate/packets/packet_kernel_sse2.cpp
                            PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  # (-Wno-uninitialized: GCC 12's own avx2intrin.h and avx512fintrin.h trip it in their
  # gathers and conversions, through _mm256_undefined_* and _mm512_undefined_*.)
  set_source_files_properties(render/integrate/packets/packet_kernel_avx2.cpp
                              PROPERTIES COMPILE_OPTIONS "-mavx2;-ffp-contract=off;-Wno-uninitialized")
  set_source_files_properties(render/integrate/packets/packet_kernel_avx512.cpp
                              PROPERTIES COMPILE_OPTIONS "-mavx512f;-ffp-contract=off;-Wno-uninitialized")
endif()
# Every symbol of the objects is hidden unless a public header marks it NYQVOL_API
# (nyqvol/core/export.h, generated below into the build tree's include folder): libnyqvol
# exports the public API only. The OpenVDB chunk readers that data/openvdb_chunks.cpp puts in
# place of libopenvdb's keep default visibility (OpenVDB's declarations say so, and so do they).
set_target_properties(nyqvol_objects PROPERTIES
  POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
# OpenVDB's headers first, under default visibility (core/openvdb_visibility.h says why).
target_compile_options(nyqvol_objects PRIVATE -include ${CMAKE_CURRENT_SOURCE_DIR}/core/openvdb_visibility.h)
# The readers and writers that need a heavy library (OpenImageIO and its codecs, GDCM, libnifti2,
# Teem) are compiled into object libraries of their own (nyqvol_add_plugin below): a plugin
# module each beside a shared libnyqvol, opened on first use (plugins/plugin_api.h), or built
# into a static libnyqvol and into nyqvol_internal (plugins/builtin_plugins.cpp).
set(nyqvol_plugins oiio dicom nifti nrrd)
if(BUILD_SHARED_LIBS)
  add_library(nyqvol $<TARGET_OBJECTS:nyqvol_objects> $<TARGET_OBJECTS:nyqvol_no_builtin_plugins>)
else()
  add_library(nyqvol $<TARGET_OBJECTS:nyqvol_objects> $<TARGET_OBJECTS:nyqvol_builtin_plugins>)
  foreach(plugin ${nyqvol_plugins})
    target_sources(nyqvol PRIVATE $<TARGET_OBJECTS:nyqvol_${plugin}_objects>)
  endforeach()
endif()
add_library(nyqvol::nyqvol ALIAS nyqvol)
set_target_properties(nyqvol PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  EXPORT_NAME nyqvol
  LINKER_LANGUAGE CXX
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
include(GenerateExportHeader)
generate_export_header(nyqvol BASE_NAME NYQVOL EXPORT_MACRO_NAME NYQVOL_API
                       EXPORT_FILE_NAME ${PROJECT_BINARY_DIR}/include/nyqvol/core/export.h)
if(BUILD_SHARED_LIBS)
  target_compile_definitions(nyqvol_objects PRIVATE nyqvol_EXPORTS)
else()
  # A static libnyqvol: NYQVOL_API is empty, for the library and its users alike.
  target_compile_definitions(nyqvol_objects PUBLIC NYQVOL_STATIC_DEFINE)
  target_compile_definitions(nyqvol PUBLIC NYQVOL_STATIC_DEFINE)
endif()

foreach(target nyqvol_objects nyqvol)
  target_compile_features(${target} PUBLIC cxx_std_17)
  # The public headers, and the generated ones (nyqvol/version.h, nyqvol/core/export.h).
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endforeach()
# Internal headers of the library (core/json_fields.h, theory/fft.h), included by part; public
# for the users of nyqvol_internal, as are the header-only dependencies they include.
target_include_directories(nyqvol_objects PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(nyqvol_objects SYSTEM PUBLIC ${NYQVOL_XSIMD_INCLUDE_DIR} ${NYQVOL_KISSFFT_INCLUDE_DIR}
                           ${NYQVOL_BLOSC_INCLUDE_DIR})
# OpenVDB, GLM and nlohmann_json appear in public headers (vdb_grid.h, sampler.h; glm vectors
# everywhere; stats_json.h's JSON object).
# PNG and EXR: written by libnyqvol itself (output/image_io.cpp), through libpng and OpenEXR's
# library (Debian libopenexr-dev), linked directly: loading it costs nyqvol --version 1 to 2 ms
# and about 1 MiB (docs/performance.md, "Start-up").
find_package(OpenEXR REQUIRED CONFIG)
set(nyqvol_private_libraries TBB::tbb ZLIB::ZLIB PNG::PNG OpenEXR::OpenEXR ${NYQVOL_BLOSC_LIBRARY})
target_link_libraries(nyqvol_objects
  PUBLIC OpenVDB::openvdb glm::glm nlohmann_json::nlohmann_json ${nyqvol_private_libraries}
  PRIVATE nyqvol_warnings)
target_link_libraries(nyqvol
  PUBLIC OpenVDB::openvdb glm::glm nlohmann_json::nlohmann_json
  PRIVATE ${nyqvol_private_libraries})
# Object libraries compiled as nyqvol_objects is, against the same headers.
function(nyqvol_add_objects target)
  add_library(${target} OBJECT ${ARGN})
  target_link_libraries(${target} PUBLIC nyqvol_objects PRIVATE nyqvol_warnings)
  set_target_properties(${target} PROPERTIES
    POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_compile_options(${target} PRIVATE -include ${CMAKE_CURRENT_SOURCE_DIR}/core/openvdb_visibility.h)
endfunction()
nyqvol_add_objects(nyqvol_no_builtin_plugins plugins/no_builtin_plugins.cpp)
nyqvol_add_objects(nyqvol_builtin_plugins plugins/builtin_plugins.cpp)
nyqvol_add_objects(nyqvol_plugin_host plugins/plugin_host.cpp)

# A plugin: its objects (nyqvol_<name>_objects) and, beside a shared libnyqvol, the module
# libnyqvol_<name>.so made of them and plugins/plugin_host.cpp, linked to libnyqvol (its public
# API) and to the plugin's own library.
function(nyqvol_add_plugin name)
  cmake_parse_arguments(arg "" "" "SOURCES;LIBRARIES;INCLUDES" ${ARGN})
  nyqvol_add_objects(nyqvol_${name}_objects ${arg_SOURCES})
  target_link_libraries(nyqvol_${name}_objects PUBLIC ${arg_LIBRARIES})
  target_include_directories(nyqvol_${name}_objects SYSTEM PUBLIC ${arg_INCLUDES})
  if(BUILD_SHARED_LIBS)
    add_library(nyqvol_${name} MODULE $<TARGET_OBJECTS:nyqvol_${name}_objects> $<TARGET_OBJECTS:nyqvol_plugin_host>)
    target_link_libraries(nyqvol_${name} PRIVATE nyqvol ${arg_LIBRARIES})
    set_target_properties(nyqvol_${name} PROPERTIES LINKER_LANGUAGE CXX)
    add_dependencies(nyqvol_plugins nyqvol_${name})
    if(NYQVOL_INSTALL)
      install(TARGETS nyqvol_${name} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
    endif()
  endif()
endfunction()
# Every plugin module, for the programs and tests that load them (add_dependencies(... nyqvol_plugins)).
add_custom_target(nyqvol_plugins)
nyqvol_add_plugin(oiio SOURCES plugins/oiio_images.cpp data/tiff_stack_io.cpp LIBRARIES OpenImageIO::OpenImageIO)
nyqvol_add_plugin(dicom SOURCES data/dicom_io.cpp LIBRARIES gdcmMSFF)
nyqvol_add_plugin(nifti SOURCES data/nifti_io.cpp LIBRARIES ${NYQVOL_NIFTI_LIBRARIES}
                  INCLUDES ${NYQVOL_NIFTI_INCLUDE_DIR})
nyqvol_add_plugin(nrrd SOURCES data/nrrd_io.cpp LIBRARIES ${NYQVOL_TEEM_LIBRARY} INCLUDES ${NYQVOL_TEEM_INCLUDE_DIR})

# The same objects as a static library, for the tests and benchmarks of internals (they include
# src/ headers and call functions libnyqvol does not export): linked instead of nyqvol::nyqvol,
# never beside it. Its users get every dependency and include folder of the objects. The chunk
# readers' object is linked into each of them whole: nothing calls it by name, so the archive
# alone would leave libopenvdb's own readers in place.
# The plugins are built in (plugins/builtin_plugins.cpp), their libraries linked.
add_library(nyqvol_internal STATIC $<TARGET_OBJECTS:nyqvol_objects> $<TARGET_OBJECTS:nyqvol_builtin_plugins>)
target_link_libraries(nyqvol_internal INTERFACE nyqvol_objects)
foreach(plugin ${nyqvol_plugins})
  target_sources(nyqvol_internal PRIVATE $<TARGET_OBJECTS:nyqvol_${plugin}_objects>)
  target_link_libraries(nyqvol_internal INTERFACE nyqvol_${plugin}_objects)
endforeach()
target_sources(nyqvol_internal INTERFACE
  "$<FILTER:$<TARGET_OBJECTS:nyqvol_objects>,INCLUDE,/openvdb_chunks[.]cpp[.]o$>")

# Where the bundled data (presets) lies relative to the folder of the library, or of a program the
# library is linked into statically: installed, then in this build tree. Relative paths only, so
# a moved install prefix still finds its data (core/data_directory.cpp).
set(data_candidates "")
foreach(from ${CMAKE_INSTALL_FULL_LIBDIR} ${CMAKE_INSTALL_FULL_BINDIR})
  file(RELATIVE_PATH rel "${from}" "${CMAKE_INSTALL_FULL_DATADIR}/nyqvol")
  list(APPEND data_candidates "${rel}")
endforeach()
foreach(from src apps tests tests/bench fuzz)
  file(RELATIVE_PATH rel "${PROJECT_BINARY_DIR}/${from}" "${PROJECT_SOURCE_DIR}/data")
  list(APPEND data_candidates "${rel}")
endforeach()
list(JOIN data_candidates ":" data_candidates)
target_compile_definitions(nyqvol_objects PRIVATE NYQVOL_DATA_CANDIDATES="${data_candidates}")
# A sanitized library needs its runtime linked first into every program that loads it: the
# installed and the build-tree (export(TARGETS)) targets carry the link flags, so find_package(nyqvol)
# consumers get them too, from an install prefix or from the build folder.
if(NYQVOL_SANITIZE)
  target_link_options(nyqvol INTERFACE ${NYQVOL_SANITIZE_FLAGS})
endif()
