# A C program outside the project (no C++ compiler enabled): the C API's example, haptic_loop,
# built from the installed package with find_package(gf COMPONENTS capi). run.sh checks its link
# line and runs it.
cmake_minimum_required(VERSION 3.25)
project(capi_c_consumer C)
set(CMAKE_C_STANDARD 11)
find_package(gf REQUIRED COMPONENTS capi)
find_package(Threads REQUIRED)
add_executable(haptic_loop ${CMAKE_CURRENT_SOURCE_DIR}/../../../../examples/haptic_loop.c)
target_link_libraries(haptic_loop PRIVATE gf::capi Threads::Threads m)
