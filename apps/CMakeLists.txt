add_executable(nyqvol_cli nyqvol/main.cpp nyqvol/progress.cpp nyqvol/spectrum_command.cpp nyqvol/signals.cpp
               nyqvol/distributed.cpp)
set_target_properties(nyqvol_cli PROPERTIES OUTPUT_NAME nyqvol)
target_link_libraries(nyqvol_cli PRIVATE nyqvol::nyqvol CLI11::CLI11 nlohmann_json::nlohmann_json nyqvol_warnings)
target_compile_definitions(nyqvol_cli PRIVATE NYQVOL_VERSION="${PROJECT_VERSION}")
# Sort-last rendering under mpirun (apps/nyqvol/distributed.h): optional, so a machine without
# MPI builds and tests everything else.
if(NYQVOL_MPI)  # found in the top-level CMakeLists.txt, so the tests see mpiexec too
  target_link_libraries(nyqvol_cli PRIVATE MPI::MPI_CXX)
  target_compile_definitions(nyqvol_cli PRIVATE NYQVOL_WITH_MPI=1)
endif()
if(NYQVOL_INSTALL)
  install(TARGETS nyqvol_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
