# libFuzzer targets (NYQVOL_FUZZ=ON, clang). Run them with scripts/fuzz.sh.
set(NYQVOL_FUZZ_TARGETS fuzz_raw fuzz_nrrd fuzz_nifti fuzz_vdb fuzz_tf_json fuzz_tf2d_json fuzz_camera_json fuzz_dicom fuzz_tiff fuzz_metaimage)
if(NOT NYQVOL_FUZZ)
  # The test build compiles the targets' sources (not linked: no libFuzzer runtime here), so a
  # change to the library's interface that breaks a fuzz target fails the ordinary build.
  list(TRANSFORM NYQVOL_FUZZ_TARGETS APPEND .cpp OUTPUT_VARIABLE fuzz_sources)
  add_library(fuzz_sources_compile OBJECT ${fuzz_sources})
  target_link_libraries(fuzz_sources_compile PRIVATE nyqvol::nyqvol nyqvol_warnings)
  return()
endif()
foreach(target ${NYQVOL_FUZZ_TARGETS})
  add_executable(${target} ${target}.cpp bounded_new.cpp)
  target_link_libraries(${target} PRIVATE nyqvol::nyqvol nyqvol_warnings)
  if(TARGET nyqvol_plugins)
    add_dependencies(${target} nyqvol_plugins)  # the readers libnyqvol opens (src/plugins/)
  endif()
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
add_custom_target(fuzz_all DEPENDS ${NYQVOL_FUZZ_TARGETS})

# Regenerates fuzz/corpus/ from data/ (not a fuzz target): make_seeds DATA_DIR CORPUS_DIR.
add_executable(make_seeds make_seeds.cpp)
target_link_libraries(make_seeds PRIVATE nyqvol::nyqvol nyqvol_warnings)
target_include_directories(make_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/tiff_bytes.h
