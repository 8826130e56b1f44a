# A consumer of the installed deapfit, configured by run.cmake with CMAKE_PREFIX_PATH = the prefix.
cmake_minimum_required(VERSION 3.18)
project(deapfit_consumer LANGUAGES C CXX)
find_package(deapfit 0.1 CONFIG REQUIRED)
add_executable(hello_c hello.c)
target_link_libraries(hello_c PRIVATE deapfit::deapfit)
add_executable(hello_cxx hello.cpp)
target_link_libraries(hello_cxx PRIVATE deapfit::deapfit)
