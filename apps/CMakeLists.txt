add_executable(nyqvol_cli nyqvol/main.cpp nyqvol/volume_args.cpp nyqvol/scene_args.cpp nyqvol/render_command.cpp
               nyqvol/sort_last_command.cpp nyqvol/compare_command.cpp nyqvol/info_command.cpp
               nyqvol/spectrum_command.cpp nyqvol/progress.cpp nyqvol/signals.cpp)
set_target_properties(nyqvol_cli PROPERTIES OUTPUT_NAME nyqvol)
add_dependencies(nyqvol_cli nyqvol_plugins)  # the readers and writers libnyqvol opens (src/plugins/)
# `nyqvol view`: a local HTTP server (cpp-httplib, Debian's libcpp-httplib-dev) and the page of
# apps/nyqvol/view/, embedded as bytes at build time (view/embed.cmake), so nothing is read at run time.
find_package(PkgConfig REQUIRED)
pkg_check_modules(NYQVOL_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
set(nyqvol_view_files ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view/index.html ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view/view.js
                      ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view/view.css)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp
                   COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp
                           "-DFILES=${nyqvol_view_files}" -P ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view/embed.cmake
                   DEPENDS ${nyqvol_view_files} ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view/embed.cmake VERBATIM)
target_sources(nyqvol_cli PRIVATE nyqvol/view_command.cpp nyqvol/view/view_session.cpp nyqvol/view/view_text.cpp
                                  ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp)
target_include_directories(nyqvol_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/nyqvol/view)
target_link_libraries(nyqvol_cli PRIVATE PkgConfig::NYQVOL_HTTPLIB ZLIB::ZLIB)
# The ranks and their exchange (apps/nyqvol/distributed.h): the CLI's, and the MPI benchmark's.
add_library(nyqvol_distributed STATIC nyqvol/distributed.cpp)
target_link_libraries(nyqvol_distributed PUBLIC nyqvol::nyqvol PRIVATE nyqvol_warnings)
target_link_libraries(nyqvol_cli PRIVATE nyqvol::nyqvol nyqvol_distributed CLI11::CLI11 nlohmann_json::nlohmann_json
                      nyqvol_warnings)
# Sort-last rendering under mpirun: optional, so a machine without MPI builds and tests everything
# else (without it, distributed.cpp is one rank and does nothing).
if(NYQVOL_MPI)  # found in the top-level CMakeLists.txt, so the tests see mpiexec too
  target_link_libraries(nyqvol_distributed PUBLIC MPI::MPI_CXX)
  target_compile_definitions(nyqvol_distributed PRIVATE NYQVOL_WITH_MPI=1)
endif()
if(NYQVOL_INSTALL)
  install(TARGETS nyqvol_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
