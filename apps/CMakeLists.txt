add_executable(nyqvol_cli nyqvol/main.cpp nyqvol/volume_args.cpp nyqvol/scene_args.cpp nyqvol/render_command.cpp
               nyqvol/sort_last_command.cpp nyqvol/compare_command.cpp nyqvol/info_command.cpp
               nyqvol/spectrum_command.cpp nyqvol/progress.cpp nyqvol/signals.cpp)
set_target_properties(nyqvol_cli PROPERTIES OUTPUT_NAME nyqvol)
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
