# A program outside the project that uses the installed package (the consumer test).
cmake_minimum_required(VERSION 3.20)
project(nyqvol_consumer LANGUAGES CXX)
find_package(nyqvol 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE nyqvol::nyqvol)
# nyqvol/version.h must say the version the package says.
target_compile_definitions(consumer PRIVATE NYQVOL_EXPECTED_VERSION="${nyqvol_VERSION}")
