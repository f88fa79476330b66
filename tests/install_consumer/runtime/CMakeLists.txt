# A haptics-style program outside the project that wants only the runtime: it links gf::runtime
# and nothing that the precomputation needs (CGAL, TetGen, CHOLMOD). run.sh checks its link line.
cmake_minimum_required(VERSION 3.25)
project(runtime_consumer CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(gf REQUIRED COMPONENTS runtime)
add_executable(runtime_consumer main.cpp)
target_link_libraries(runtime_consumer PRIVATE gf::runtime)
