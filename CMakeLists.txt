cmake_minimum_required(VERSION 3.20)
project(nyqvol VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Nyquist-aware CPU volume ray caster (Bergner et al. 2006)")

if(CMAKE_PROJECT_NAME STREQUAL PROJECT_NAME)
  set(NYQVOL_TOP_LEVEL ON)
else()
  set(NYQVOL_TOP_LEVEL OFF)
endif()

option(NYQVOL_BUILD_APPS "Build the nyqvol command-line program" ${NYQVOL_TOP_LEVEL})
option(NYQVOL_BUILD_TESTS "Build the Catch2 tests and benchmarks" ${NYQVOL_TOP_LEVEL})
option(NYQVOL_INSTALL "Generate install rules and the CMake package" ${NYQVOL_TOP_LEVEL})
option(NYQVOL_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(NYQVOL_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
option(NYQVOL_MPI "Build nyqvol render with sort-last rendering under mpirun (needs MPI, e.g. Debian's libopenmpi-dev)" OFF)

set(NYQVOL_PYTHON AUTO CACHE STRING
    "Build the nyqvol Python module: ON, OFF, or AUTO (when Python 3 with NumPy and pybind11 are found)")
set_property(CACHE NYQVOL_PYTHON PROPERTY STRINGS AUTO ON OFF)
option(BUILD_SHARED_LIBS "Build libnyqvol as a shared library" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # Release: GCC's and Clang's CMake default flags for it are -O3 -DNDEBUG (the OpenVDB samplers
  # run about 2x slower at -O2).
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_EXTENSIONS OFF)

include(GNUInstallDirs)

# Installed programs and the library find libnyqvol beside them, wherever the prefix is moved.
file(RELATIVE_PATH nyqvol_bin_to_lib "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_LIBDIR}")
set(CMAKE_INSTALL_RPATH "$ORIGIN/${nyqvol_bin_to_lib}" "$ORIGIN")

# Debian ships only FindOpenVDB.cmake, in a folder that is not on the default module path.
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_path(NYQVOL_OPENVDB_MODULE_DIR FindOpenVDB.cmake
          PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB
          DOC "Folder holding OpenVDB's FindOpenVDB.cmake")
if(NYQVOL_OPENVDB_MODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH "${NYQVOL_OPENVDB_MODULE_DIR}")
endif()

find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(glm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
# libpng: libnyqvol writes PNG itself (src/output/image_io.cpp), so a render never loads OpenImageIO.
find_package(PNG REQUIRED)
# Blosc (Debian libblosc-dev, which libopenvdb-dev pulls in): OpenVDB 10 reads damaged blosc and
# zip chunks past the end of its buffers; src/data/openvdb_chunks.cpp replaces those two readers
# with checked ones and decodes blosc itself.
find_path(NYQVOL_BLOSC_INCLUDE_DIR blosc.h DOC "Folder holding blosc.h (libblosc-dev)")
find_library(NYQVOL_BLOSC_LIBRARY blosc DOC "libblosc (libblosc-dev)")
if(NOT (NYQVOL_BLOSC_INCLUDE_DIR AND NYQVOL_BLOSC_LIBRARY))
  message(FATAL_ERROR "Blosc not found (blosc.h, libblosc): install libblosc-dev (scripts/setup.sh does)")
endif()
# Header-only SIMD for the ray packets (src/render/integrate/packets/packet_kernel.h); Debian: libxsimd-dev. Its
# headers only: Debian's xsimd CMake target asks to link xtl, which xsimd does not need.
find_path(NYQVOL_XSIMD_INCLUDE_DIR xsimd/xsimd.hpp DOC "Folder holding xsimd/xsimd.hpp (libxsimd-dev)")
if(NOT NYQVOL_XSIMD_INCLUDE_DIR)
  message(FATAL_ERROR "xsimd not found: install libxsimd-dev (scripts/setup.sh does)")
endif()
# DICOM (Debian libgdcm-dev): GDCM's own package config; its gdcmMSFF target reads images.
find_package(GDCM REQUIRED CONFIG)
# KissFFT's header-only C++ template (Debian libkissfft-dev); no library is linked.
find_path(NYQVOL_KISSFFT_INCLUDE_DIR kissfft/kissfft.hh DOC "Folder holding kissfft/kissfft.hh")
if(NOT NYQVOL_KISSFFT_INCLUDE_DIR)
  message(FATAL_ERROR "KissFFT not found (kissfft/kissfft.hh): install libkissfft-dev or set NYQVOL_KISSFFT_INCLUDE_DIR")
endif()
# NIfTI-1/2 through libnifti2 (reads both versions). Found by hand: Debian's NIFTIConfig.cmake
# names files under /usr/lib that the package installs under /usr/lib/<arch>.
find_library(NYQVOL_NIFTI2_LIBRARY nifti2 DOC "libnifti2 (Debian libnifti2-dev)")
find_library(NYQVOL_ZNZ_LIBRARY znz DOC "libznz, libnifti's zlib wrapper")
find_path(NYQVOL_NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti DOC "Folder holding nifti2_io.h")
if(NOT (NYQVOL_NIFTI2_LIBRARY AND NYQVOL_ZNZ_LIBRARY AND NYQVOL_NIFTI_INCLUDE_DIR))
  message(FATAL_ERROR "NIfTI library not found (nifti2_io.h, libnifti2, libznz): install libnifti2-dev")
endif()
set(NYQVOL_NIFTI_LIBRARIES ${NYQVOL_NIFTI2_LIBRARY} ${NYQVOL_ZNZ_LIBRARY})
# Teem's nrrd library (Debian libteem-dev: libteem in /usr/lib, headers in /usr/include/teem).
find_library(NYQVOL_TEEM_LIBRARY teem PATH_SUFFIXES Teem-1.12.0 DOC "libteem (Debian libteem-dev)")
find_path(NYQVOL_TEEM_INCLUDE_DIR teem/nrrd.h DOC "Folder holding teem/nrrd.h")
if(NOT (NYQVOL_TEEM_LIBRARY AND NYQVOL_TEEM_INCLUDE_DIR))
  message(FATAL_ERROR "Teem not found (teem/nrrd.h, libteem): install libteem-dev")
endif()
find_package(OpenImageIO REQUIRED CONFIG)
include(nyqvolFixOIIO)
nyqvol_fix_oiio_target()

add_library(nyqvol_warnings INTERFACE)
target_compile_options(nyqvol_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter)

# Sanitizers apply to every target (library, tests, apps, fuzzers): an instrumented test linked to
# an uninstrumented library would miss most of what it is for.
if(NYQVOL_SANITIZE)
  set(NYQVOL_SANITIZE_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_compile_options(${NYQVOL_SANITIZE_FLAGS})
  add_link_options(${NYQVOL_SANITIZE_FLAGS})
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_compile_options(-fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/cmake/sanitizer_ignorelist.txt)
  endif()
endif()
if(NYQVOL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "NYQVOL_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14")
  endif()
  # Coverage instrumentation for libFuzzer in the library too; the fuzz targets add -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

if(NYQVOL_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
endif()
# nyqvol/version.h (NYQVOL_VERSION_MAJOR, _MINOR, _PATCH, _STRING) from project(VERSION), into the
# build tree's include folder beside nyqvol/core/export.h (src/CMakeLists.txt); both installed.
configure_file(cmake/version.h.in ${PROJECT_BINARY_DIR}/include/nyqvol/version.h @ONLY)
add_subdirectory(src)
# find_package(nyqvol) works against this build folder too (-Dnyqvol_DIR=<build folder>): the
# library as built here, under the installed package's config and version files.
include(CMakePackageConfigHelpers)
export(TARGETS nyqvol NAMESPACE nyqvol:: FILE ${PROJECT_BINARY_DIR}/nyqvolTargets.cmake)
configure_package_config_file(cmake/nyqvolConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/nyqvolConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nyqvol)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/nyqvolConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
configure_file(cmake/nyqvolFixOIIO.cmake ${PROJECT_BINARY_DIR}/nyqvolFixOIIO.cmake COPYONLY)
if(NYQVOL_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  add_subdirectory(apps)
endif()
if(NOT NYQVOL_PYTHON STREQUAL "OFF")
  # Debian's python3, whose numpy and pytest the setup installs, before any other on PATH (a
  # pyenv shim's interpreter has neither).
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  if(NYQVOL_PYTHON STREQUAL "ON")
    set(nyqvol_python_required REQUIRED)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy ${nyqvol_python_required})
  if(Python3_FOUND)
    find_package(pybind11 2.6 CONFIG ${nyqvol_python_required})
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(NYQVOL_WITH_PYTHON ON)
    add_subdirectory(python)
  else()
    message(STATUS "nyqvol: Python module not built (needs python3-dev, python3-numpy and pybind11-dev)")
  endif()
endif()
if(NYQVOL_BUILD_TESTS)
  enable_testing()
  find_package(Catch2 2 REQUIRED)
  add_subdirectory(tests)
endif()
if(NYQVOL_FUZZ OR (NYQVOL_BUILD_TESTS AND NOT NYQVOL_SANITIZE))
  add_subdirectory(fuzz)
endif()

if(NYQVOL_INSTALL)
  install(TARGETS nyqvol EXPORT nyqvolTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY include/nyqvol DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY ${PROJECT_BINARY_DIR}/include/nyqvol DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})  # generated
  install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/nyqvol)
  install(EXPORT nyqvolTargets NAMESPACE nyqvol:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nyqvol)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nyqvolConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/nyqvolConfigVersion.cmake
                cmake/nyqvolFixOIIO.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nyqvol)
endif()
