# test_install: cmake --install the build into a fresh prefix, then build a C and a C++ program
# against it through find_package(deapfit) and through pkg-config, run them and compare what they
# print with the project version. Variables: BUILD_DIR SOURCE_DIR WORK_DIR EXPECTED_VERSION
# C_COMPILER CXX_COMPILER GENERATOR SHARED, and EXTRA_FLAGS for every compile and link (the
# sanitizer flags of a sanitized build).
function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "test_install: ${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(run_out "${out}" PARENT_SCOPE)
endfunction()

set(prefix ${WORK_DIR}/prefix)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
run("install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
file(GLOB pc_file ${prefix}/lib*/pkgconfig/deapfit.pc ${prefix}/lib*/*/pkgconfig/deapfit.pc)
file(GLOB config_file ${prefix}/lib*/cmake/deapfit/deapfitConfig.cmake
     ${prefix}/lib*/*/cmake/deapfit/deapfitConfig.cmake)
if(NOT pc_file OR NOT config_file OR NOT EXISTS ${prefix}/include/deapfit/version.h)
  message(FATAL_ERROR "test_install: the prefix lacks deapfit.pc, deapfitConfig.cmake or version.h")
endif()
get_filename_component(libdir ${pc_file} DIRECTORY)
get_filename_component(libdir ${libdir} DIRECTORY)

# 1. find_package(deapfit)
run("configure the find_package consumer" ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/cmake
    -G ${GENERATOR} -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_C_COMPILER=${C_COMPILER}
    -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_BUILD_TYPE=Release
    "-DCMAKE_C_FLAGS=${EXTRA_FLAGS}" "-DCMAKE_CXX_FLAGS=${EXTRA_FLAGS}"
    "-DCMAKE_EXE_LINKER_FLAGS=${EXTRA_FLAGS}")
run("build the find_package consumer" ${CMAKE_COMMAND} --build ${WORK_DIR}/cmake)
set(programs ${WORK_DIR}/cmake/hello_c ${WORK_DIR}/cmake/hello_cxx)

# 2. pkg-config, as a Makefile would: cc $(pkg-config --cflags --libs deapfit)
find_program(PKG_CONFIG pkg-config REQUIRED)
set(static_flag "")
if(NOT SHARED)
  set(static_flag --static)
endif()
set(ENV{PKG_CONFIG_PATH} ${libdir}/pkgconfig)
run("pkg-config" ${PKG_CONFIG} --cflags --libs ${static_flag} deapfit)
string(STRIP "${run_out}" flags)
separate_arguments(flags UNIX_COMMAND "${EXTRA_FLAGS} ${flags}")
run("cc hello.c (pkg-config)" ${C_COMPILER} ${SOURCE_DIR}/hello.c ${flags} -o ${WORK_DIR}/pc_hello_c)
run("c++ hello.cpp (pkg-config)" ${CXX_COMPILER} ${SOURCE_DIR}/hello.cpp ${flags}
    -o ${WORK_DIR}/pc_hello_cxx)
list(APPEND programs ${WORK_DIR}/pc_hello_c ${WORK_DIR}/pc_hello_cxx)

foreach(prog ${programs})
  run("${prog}" ${CMAKE_COMMAND} -E env LD_LIBRARY_PATH=${libdir} ${prog})
  string(STRIP "${run_out}" got)
  if(NOT got STREQUAL EXPECTED_VERSION)
    message(FATAL_ERROR "test_install: ${prog} printed '${got}', expected '${EXPECTED_VERSION}'")
  endif()
  message(STATUS "${prog}: ${got}")
endforeach()
