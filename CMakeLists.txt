cmake_minimum_required(VERSION 3.18)
project(deapfit VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# Release (-O3) by default: GCC vectorises the per-row loops (Yeoh basis, stress moments) only at
# -O3, and tools/bench_fit.sh measures this same build.
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(DEAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_package(PkgConfig REQUIRED)
pkg_check_modules(GSL REQUIRED IMPORTED_TARGET gsl)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
pkg_check_modules(CRYPTO REQUIRED IMPORTED_TARGET libcrypto)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
find_package(Ceres REQUIRED)
find_library(CSV_LIBRARY NAMES csv REQUIRED)
find_path(CSV_INCLUDE_DIR NAMES csv.h REQUIRED)

set(DEAP_C_WARNINGS -Wall -Wextra -pedantic -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
if(DEAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The library: every src/*.c plus the one C++ shim around Ceres. Globbing keeps adding a module to
# adding a file.
file(GLOB DEAP_LIB_C CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.c)
add_library(deapfit STATIC ${DEAP_LIB_C} src/lsq_ceres.cc)
target_include_directories(deapfit PUBLIC ${CMAKE_SOURCE_DIR}/include PRIVATE ${CMAKE_SOURCE_DIR}/src ${CSV_INCLUDE_DIR})
target_compile_options(deapfit PRIVATE $<$<COMPILE_LANGUAGE:C>:${DEAP_C_WARNINGS}>
                                       $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
target_compile_definitions(deapfit PRIVATE DEAP_VERSION="${PROJECT_VERSION}")
target_link_libraries(deapfit PUBLIC PkgConfig::GSL PkgConfig::JANSSON PkgConfig::CRYPTO Ceres::ceres ${CSV_LIBRARY} m)

# The command-line client: argv parsing and printing only.
file(GLOB DEAP_CLI_C CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/cli/*.c)
add_executable(deapfit_cli ${DEAP_CLI_C})
set_target_properties(deapfit_cli PROPERTIES OUTPUT_NAME deapfit LINKER_LANGUAGE CXX)
target_compile_options(deapfit_cli PRIVATE ${DEAP_C_WARNINGS})
target_compile_definitions(deapfit_cli PRIVATE DEAP_VERSION="${PROJECT_VERSION}"
                           DEAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_include_directories(deapfit_cli PRIVATE ${CMAKE_SOURCE_DIR}/src/cli)
target_link_libraries(deapfit_cli PRIVATE deapfit)

# Benchmarks and tools written in C (tools/*.c), built but never run by the test suite.
file(GLOB DEAP_TOOL_C CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.c)
foreach(src ${DEAP_TOOL_C})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  set_target_properties(${name} PROPERTIES LINKER_LANGUAGE CXX)
  target_compile_options(${name} PRIVATE ${DEAP_C_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE deapfit)
  target_compile_definitions(${name} PRIVATE DEAP_SOURCE_DIR_BENCH="${CMAKE_SOURCE_DIR}"
                             DEAP_CLI_BENCH="$<TARGET_FILE:deapfit_cli>")
endforeach()

# Tests: every tests/test_*.c is one cmocka program and one CTest test.
enable_testing()
file(GLOB DEAP_TEST_C CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/test_*.c)
foreach(src ${DEAP_TEST_C})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_SOURCE_DIR}/tests/testutil.c)
  set_target_properties(${name} PROPERTIES LINKER_LANGUAGE CXX)
  target_compile_options(${name} PRIVATE ${DEAP_C_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    DEAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    DEAP_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    DEAP_CLI="$<TARGET_FILE:deapfit_cli>")
  target_link_libraries(${name} PRIVATE deapfit PkgConfig::CMOCKA)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 600 ENVIRONMENT "CMOCKA_MESSAGE_OUTPUT=stdout")
  add_dependencies(${name} deapfit_cli)
endforeach()
