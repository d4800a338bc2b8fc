# Checks that the shared libnyqvol exports its public API and nothing of its internals (the
# objects are built with hidden visibility; public headers mark what is exported with NYQVOL_API,
# src/CMakeLists.txt), and that OpenVDB's chunk readers replaced by data/openvdb_chunks.cpp stay
# exported, since only an exported definition takes the place of libopenvdb's.
# Run as: cmake -DNM=<nm> -DLIBRARY=<libnyqvol.so> -DCHUNK_READERS=<ON|OFF> -P this file.
cmake_minimum_required(VERSION 3.20)
execute_process(COMMAND "${NM}" -D -C --defined-only "${LIBRARY}" RESULT_VARIABLE rc OUTPUT_VARIABLE symbols
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} failed on ${LIBRARY}: ${err}")
endif()
set(problems "")
# Public: a free function, a class's member, the exception type (catch works across the library).
foreach(public "nyqvol::loadVolume(" "nyqvol::RayCaster::render(" "typeinfo for nyqvol::InputError")
  string(FIND "${symbols}" "${public}" at)
  if(at EQUAL -1)
    list(APPEND problems "${public} is not exported")
  endif()
endforeach()
# Internal: the readers' helpers (src/data/readers.h) are not part of the API.
if(symbols MATCHES "nyqvol::readers::[A-Za-z_]+")
  list(APPEND problems "${CMAKE_MATCH_0} (internal) is exported")
endif()
if(CHUNK_READERS)
  foreach(reader bloscFromStream unzipFromStream)
    if(NOT symbols MATCHES "openvdb::v[0-9_]+::io::${reader}\\(")
      list(APPEND problems "openvdb::io::${reader} (data/openvdb_chunks.cpp) is not exported")
    endif()
  endforeach()
endif()
if(problems)
  list(JOIN problems "\n  " text)
  message(FATAL_ERROR "libnyqvol's exports:\n  ${text}")
endif()
message(STATUS "libnyqvol exports the public API and none of its internals")
