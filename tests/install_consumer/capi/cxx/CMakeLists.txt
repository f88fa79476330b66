# A C++ program outside the project that uses only the C API (gf::capi), as a C++ haptics
# application that wants a stable ABI would.
cmake_minimum_required(VERSION 3.25)
project(capi_cxx_consumer CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(gf REQUIRED COMPONENTS capi)
add_executable(capi_cxx_consumer main.cpp)
target_link_libraries(capi_cxx_consumer PRIVATE gf::capi)
