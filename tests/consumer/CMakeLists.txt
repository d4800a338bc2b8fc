# A program outside the project that uses the installed package (the consumer test).
cmake_minimum_required(VERSION 3.20)
project(nyqvol_consumer LANGUAGES CXX)
find_package(nyqvol 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE nyqvol::nyqvol)
