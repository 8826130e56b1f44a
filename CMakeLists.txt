cmake_minimum_required(VERSION 3.18)
project(deapfit VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# Release (-O3) by default: GCC vectorises the per-row loops (Yeoh basis, stress moments) only at
# -O3, and tools/bench_fit.sh measures this same build. Only when deapfit is the top project: as a
# subproject the parent decides.
string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" DEAP_TOP_LEVEL)
if(DEAP_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

include(CTest) # BUILD_TESTING, ON by default
option(DEAP_BUILD_TESTING "Build deapfit's tests (default: only when deapfit is the top project)"
       ${DEAP_TOP_LEVEL})
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(BUILD_SHARED_LIBS "Build libdeapfit as a shared library (exports only the DEAP_API symbols)"
       OFF)
option(DEAP_WITH_CERES "Build the \"ceres\" least-squares backend (needs Ceres Solver)" ON)
option(DEAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DEAP_WERROR "Treat compiler warnings as errors (tools/test.sh turns this on)" OFF)
option(DEAP_BUILD_CLI "Build the deapfit command (the only part that needs PLplot, for --plot)" ON)
option(DEAP_BUILD_TOOLS
       "Build the benchmarks and fuzz drivers of tools/ (default: only when deapfit is the top project)"
       ${DEAP_TOP_LEVEL})
if(DEAP_BUILD_TESTING AND NOT DEAP_BUILD_CLI)
  message(STATUS "deapfit: DEAP_BUILD_CLI is OFF, so are the tests (they run the command)")
  set(DEAP_BUILD_TESTING OFF)
endif()

# Dependencies: the same file is installed and read again by deapfitConfig.cmake.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/deapfitDependencies.cmake)
if(BUILD_TESTING AND DEAP_BUILD_TESTING)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
endif()

set(DEAP_C_WARNINGS -Wall -Wextra -pedantic -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
set(DEAP_CXX_WARNINGS -Wall -Wextra)
if(DEAP_WERROR)
  list(APPEND DEAP_C_WARNINGS -Werror)
  list(APPEND DEAP_CXX_WARNINGS -Werror)
endif()
if(DEAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The generated version header (include/deapfit/version.h in the build tree).
set(DEAP_GENERATED_INCLUDE ${PROJECT_BINARY_DIR}/include)
configure_file(${PROJECT_SOURCE_DIR}/include/deapfit/version.h.in
               ${DEAP_GENERATED_INCLUDE}/deapfit/version.h @ONLY)

# ---------------------------------------------------------------------------------------------
# The library. Every source is listed: a contributor who adds a module adds its file here.
# ---------------------------------------------------------------------------------------------
set(DEAP_LIB_SOURCES
    src/annulus.c
    src/bench_trace.c
    src/check.c
    src/check_curves.c
    src/check_history.c
    src/check_qa.c
    src/check_reference.c
    src/check_reference_json.c
    src/dma_prony.c
    src/dma_read.c
    src/dma_shift.c
    src/error.c
    src/fe_export.c
    src/fidelity.c
    src/figure_data.c
    src/fit.c
    src/fit_cv.c
    src/fit_eval.c
    src/fit_fold.c
    src/fit_problem.c
    src/fit_search.c
    src/fit_solve.c
    src/fit_start.c
    src/fit_stats.c
    src/fit_stream.c
    src/io.c
    src/lsq.c
    src/lsq_gsl.c
    src/lsq_lm.c
    src/measure.c
    src/measure_numeric.c
    src/model.c
    src/params.c
    src/params_covariance.c
    src/params_access.c
    src/prony.c
    src/qlv.c
    src/read_capped.c
    src/record.c
    src/record_check.c
    src/record_columns.c
    src/record_csv.c
    src/record_number.c
    src/record_set.c
    src/rowqr.c
    src/scene.c
    src/sim.c
    src/sim_frame.c
    src/sim_json.c
    src/sim_limits.c
    src/sim_cycles.c
    src/sim_ode.c
    src/sim_qs.c
    src/sim_result_access.c
    src/sweep.c
    src/synth.c
    src/uncertainty.c
    src/units.c
    src/uq_covariance.c
    src/uq_json.c
    src/uq_result_access.c
    src/version.c)
if(DEAP_WITH_CERES)
  list(APPEND DEAP_LIB_SOURCES src/lsq_ceres.cc) # the one C++ shim, around Ceres
endif()
set(DEAP_PUBLIC_HEADERS
    include/deapfit/check.h
    include/deapfit/deapfit.h
    include/deapfit/dma.h
    include/deapfit/error.h
    include/deapfit/export.h
    include/deapfit/fe_export.h
    include/deapfit/fit.h
    include/deapfit/io.h
    include/deapfit/lsq.h
    include/deapfit/measure.h
    include/deapfit/model.h
    include/deapfit/params.h
    include/deapfit/record.h
    include/deapfit/sim.h
    include/deapfit/synth.h
    include/deapfit/uncertainty.h
    ${DEAP_GENERATED_INCLUDE}/deapfit/version.h)

# Compiled once, with hidden visibility: only declarations marked DEAP_API leave a shared build.
add_library(deapfit_objects OBJECT ${DEAP_LIB_SOURCES})
set_target_properties(deapfit_objects PROPERTIES C_VISIBILITY_PRESET hidden
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                      POSITION_INDEPENDENT_CODE ON) # a static archive links into a plugin .so too
target_include_directories(deapfit_objects
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${DEAP_GENERATED_INCLUDE}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(deapfit_objects PRIVATE $<$<COMPILE_LANGUAGE:C>:${DEAP_C_WARNINGS}>
                                               $<$<COMPILE_LANGUAGE:CXX>:${DEAP_CXX_WARNINGS}>)
target_compile_definitions(deapfit_objects PRIVATE DEAP_BUILDING_LIBRARY
                           $<$<BOOL:${BUILD_SHARED_LIBS}>:DEAP_SHARED>
                           $<$<BOOL:${DEAP_WITH_CERES}>:DEAP_HAVE_CERES>)
target_link_libraries(deapfit_objects PRIVATE ${DEAP_DEPENDENCIES})

# The installed library: static by default, shared with BUILD_SHARED_LIBS=ON. Dependencies are
# PRIVATE (a static build still carries them as link-only, found again by deapfitConfig.cmake).
add_library(deapfit $<TARGET_OBJECTS:deapfit_objects>)
add_library(deapfit::deapfit ALIAS deapfit)
set_target_properties(deapfit PROPERTIES VERSION ${PROJECT_VERSION}
                      SOVERSION ${PROJECT_VERSION_MAJOR} LINKER_LANGUAGE CXX)
target_include_directories(deapfit PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${DEAP_GENERATED_INCLUDE}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(deapfit INTERFACE $<$<BOOL:${BUILD_SHARED_LIBS}>:DEAP_SHARED>)
target_link_libraries(deapfit PRIVATE ${DEAP_DEPENDENCIES})
if(BUILD_SHARED_LIBS AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  target_link_options(deapfit PRIVATE -Wl,--version-script=${PROJECT_SOURCE_DIR}/cmake/deapfit.map)
  set_property(TARGET deapfit APPEND PROPERTY LINK_DEPENDS ${PROJECT_SOURCE_DIR}/cmake/deapfit.map)
endif()

# In-tree programs (CLI, tests, tools) may call private deap_ functions, which a shared build
# hides: they link this static archive of the same objects. With a static deapfit it is deapfit.
if(BUILD_SHARED_LIBS)
  add_library(deapfit_internal STATIC $<TARGET_OBJECTS:deapfit_objects>)
  target_include_directories(deapfit_internal PUBLIC ${PROJECT_SOURCE_DIR}/include
                             ${DEAP_GENERATED_INCLUDE})
  target_link_libraries(deapfit_internal PUBLIC ${DEAP_DEPENDENCIES})
  set_target_properties(deapfit_internal PROPERTIES LINKER_LANGUAGE CXX)
else()
  add_library(deapfit_internal ALIAS deapfit)
endif()

# ---------------------------------------------------------------------------------------------
# The command-line client: argv parsing and printing only.
# ---------------------------------------------------------------------------------------------
if(DEAP_BUILD_CLI)
add_executable(deapfit_cli
    src/cli/cli_batch.c
    src/cli/cli_check.c
    src/cli/cli_common.c
    src/cli/cli_dma.c
    src/cli/cli_progress.c
    src/cli/cli_export.c
    src/cli/cli_fit.c
    src/cli/cli_help.c
    src/cli/cli_main_sim.c
    src/cli/cli_measure.c
    src/cli/cli_opt.c
    src/cli/cli_opt_groups.c
    src/cli/cli_plot.c
    src/cli/cli_plot_measure.c
    src/cli/cli_plot_params.c
    src/cli/cli_plot_sim.c
    src/cli/cli_predict.c
    src/cli/cli_qa.c
    src/cli/cli_curves.c
    src/cli/cli_plot_history.c
    src/cli/cli_refit.c
    src/cli/cli_simulate.c
    src/cli/cli_synth.c
    src/cli/cli_uq.c
    src/cli/main.c)
set_target_properties(deapfit_cli PROPERTIES OUTPUT_NAME deapfit LINKER_LANGUAGE CXX)
target_compile_options(deapfit_cli PRIVATE ${DEAP_C_WARNINGS})
target_include_directories(deapfit_cli PRIVATE ${PROJECT_SOURCE_DIR}/src/cli ${PROJECT_SOURCE_DIR}/src)
# Literature parameter sets (deapfit check): the source tree's, or the installed copy beside the
# binary (cli_check.c looks for both).
target_compile_definitions(deapfit_cli PRIVATE
                           DEAP_LITERATURE_DIR="${PROJECT_SOURCE_DIR}/datasets/literature")
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot) # --plot DIR (CLI only)
target_link_libraries(deapfit_cli PRIVATE deapfit_internal PkgConfig::PLPLOT PkgConfig::JANSSON)

# The man page, generated from the program's own help texts (tools/gen_man.sh).
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/deapfit.1
                   COMMAND bash ${PROJECT_SOURCE_DIR}/tools/gen_man.sh $<TARGET_FILE:deapfit_cli>
                           ${PROJECT_BINARY_DIR}/deapfit.1
                   DEPENDS deapfit_cli ${PROJECT_SOURCE_DIR}/tools/gen_man.sh
                   COMMENT "Generating the deapfit(1) man page from deapfit --help")
add_custom_target(deapfit_man ALL DEPENDS ${PROJECT_BINARY_DIR}/deapfit.1)
endif()

# Benchmarks and tools written in C, built but never run by the test suite.
set(DEAP_TOOLS bench_fit bench_fold bench_joint bench_lsq bench_qlv bench_read bench_sim
    bench_speed_error bench_uq fuzz_dma fuzz_params fuzz_record fuzz_scene)
if(DEAP_BUILD_TOOLS AND DEAP_BUILD_CLI) # bench_fit and others run the command
foreach(name ${DEAP_TOOLS})
  add_executable(${name} tools/${name}.c)
  set_target_properties(${name} PROPERTIES LINKER_LANGUAGE CXX)
  target_compile_options(${name} PRIVATE ${DEAP_C_WARNINGS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE deapfit_internal)
  target_compile_definitions(${name} PRIVATE DEAP_SOURCE_DIR_BENCH="${PROJECT_SOURCE_DIR}"
                             DEAP_CLI_BENCH="$<TARGET_FILE:deapfit_cli>")
endforeach()
# bench_speed_error times the phases of a fit and counts its QLV histories (tools/bench_speed_error.c)
target_link_options(bench_speed_error PRIVATE "LINKER:--wrap=deap_qlv_stress,--wrap=deap__problem_build"
                    "LINKER:--wrap=deap__varpro_taus,--wrap=deap__prony_linear_start,--wrap=deap__fit_finish")
endif()

# ---------------------------------------------------------------------------------------------
# Install: library, headers, CLI, CMake package (find_package(deapfit)) and pkg-config file.
# ---------------------------------------------------------------------------------------------
install(TARGETS deapfit EXPORT deapfitTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${DEAP_PUBLIC_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/deapfit)
if(DEAP_BUILD_CLI)
  install(TARGETS deapfit_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY datasets/literature/ DESTINATION ${CMAKE_INSTALL_DATADIR}/deapfit/literature)
  install(FILES ${PROJECT_BINARY_DIR}/deapfit.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()
install(FILES docs/model.md docs/simulator.md docs/conventions.md docs/fe_export.md
              docs/uncertainty.md docs/robustness.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

set(DEAP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/deapfit)
install(EXPORT deapfitTargets NAMESPACE deapfit:: DESTINATION ${DEAP_CMAKE_DIR})
configure_package_config_file(cmake/deapfitConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/deapfitConfig.cmake
                              INSTALL_DESTINATION ${DEAP_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/deapfitConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/deapfitConfig.cmake
              ${PROJECT_BINARY_DIR}/deapfitConfigVersion.cmake
              cmake/deapfitDependencies.cmake
        DESTINATION ${DEAP_CMAKE_DIR})

# pkg-config: a static libdeapfit needs its dependencies on the link line (Libs.private).
set(DEAP_PC_REQUIRES_PRIVATE "gsl jansson libcrypto")
set(DEAP_PC_LIBS_PRIVATE "-lcsv -pthread -lm")
if(DEAP_WITH_CERES)
  string(PREPEND DEAP_PC_LIBS_PRIVATE "-lceres ")
endif()
string(APPEND DEAP_PC_LIBS_PRIVATE " -lstdc++")
# Relocatable: the prefix is found from the .pc file's own directory.
file(RELATIVE_PATH DEAP_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" DEAP_PC_TO_PREFIX "${DEAP_PC_TO_PREFIX}")
configure_file(cmake/deapfit.pc.in ${PROJECT_BINARY_DIR}/deapfit.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/deapfit.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# ---------------------------------------------------------------------------------------------
# Tests: each tests/test_NAME.c is one cmocka program and one CTest test NAME.
# ---------------------------------------------------------------------------------------------
if(BUILD_TESTING AND DEAP_BUILD_TESTING)
  set(DEAP_TESTS test_annulus test_annulus_cauchy test_bench_trace test_check test_cli test_cli_data
      test_check_curves test_cli_fit test_cli_opts test_cli_robust test_cli_robust2 test_corpus test_cv test_dma
      test_dma_synth test_export test_export_ccx test_fit test_fit_factor test_fit_stream
      test_formulation test_fuzz_replay test_hard test_hard_sim test_help test_io test_lsq
      test_lsq_errors test_measure test_model test_nnls test_params test_params_read test_plot
      test_prony_fit test_prony_joint test_prony_terms test_qa test_qlv test_record
      test_record_number test_record_set test_record_stream test_result_access test_robust_inputs
      test_rowqr test_sim test_sim_cycles test_sim_film test_sim_ledger test_slack test_uncertainty)
  foreach(name ${DEAP_TESTS})
    add_executable(${name} tests/${name}.c tests/testutil.c)
    set_target_properties(${name} PROPERTIES LINKER_LANGUAGE CXX)
    target_compile_options(${name} PRIVATE ${DEAP_C_WARNINGS})
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
    target_compile_definitions(${name} PRIVATE
      DEAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      DEAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
      DEAP_CLI="$<TARGET_FILE:deapfit_cli>")
    target_link_libraries(${name} PRIVATE deapfit_internal PkgConfig::CMOCKA PkgConfig::GSL)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES TIMEOUT 600 ENVIRONMENT "CMOCKA_MESSAGE_OUTPUT=stdout")
    add_dependencies(${name} deapfit_cli)
  endforeach()
  # The fuzz targets' entry points (tools/fuzz_*.c, renamed) for the corpus replay.
  target_sources(test_fuzz_replay PRIVATE tests/fuzz_entry_record.c tests/fuzz_entry_params.c
                                          tests/fuzz_entry_scene.c tests/fuzz_entry_dma.c)
  target_include_directories(test_fuzz_replay PRIVATE ${PROJECT_SOURCE_DIR}/tools)
  add_dependencies(test_help deapfit_man) # test_help reads the generated man page
  # PLplot's driver loader and fontconfig keep allocations to the end of the process (sanitized
  # build): tests/lsan.supp names those libraries only.
  # test_qa draws control charts (check --history --plot), so it needs the same suppressions.
  set_tests_properties(test_plot test_qa PROPERTIES ENVIRONMENT
    "CMOCKA_MESSAGE_OUTPUT=stdout;LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/lsan.supp")
  # Without DEAP_WITH_CERES the backend sweeps skip only their "ceres" cases (tu_has_backend).
  # No source file over 800 lines (tools/check_size.sh also lists functions over 120 lines).
  add_test(NAME test_size COMMAND bash ${PROJECT_SOURCE_DIR}/tools/check_size.sh)
  # README.md's example outputs against a fresh run on the bundled data, and its command table
  # against `deapfit --help` (tools/readme.sh; skipped under the sanitizers: same outputs, slower).
  add_test(NAME test_readme COMMAND bash ${PROJECT_SOURCE_DIR}/tools/readme.sh --check)
  set_tests_properties(test_readme PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
    ENVIRONMENT "DEAPFIT=$<TARGET_FILE:deapfit_cli>")

  # A sanitized libdeapfit needs its consumers built with the same runtime.
  set(DEAP_CONSUMER_FLAGS "")
  if(DEAP_SANITIZE)
    set(DEAP_CONSUMER_FLAGS "-fsanitize=address,undefined")
  endif()
  # Installs this build into a temporary prefix and builds a C and a C++ program against it,
  # through find_package(deapfit) and through pkg-config.
  add_test(NAME test_install
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                   -DSOURCE_DIR=${PROJECT_SOURCE_DIR}/tests/install
                   -DWORK_DIR=${PROJECT_BINARY_DIR}/test_install
                   -DEXPECTED_VERSION=${PROJECT_VERSION}
                   -DC_COMPILER=${CMAKE_C_COMPILER} -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
                   "-DGENERATOR=${CMAKE_GENERATOR}" -DSHARED=${BUILD_SHARED_LIBS}
                   "-DEXTRA_FLAGS=${DEAP_CONSUMER_FLAGS}"
                   -P ${PROJECT_SOURCE_DIR}/tests/install/run.cmake)
  set_tests_properties(test_install PROPERTIES TIMEOUT 120)
  # The packaging contract: the umbrella header complete, every declared function exported
  # (nm -D of a shared build, the objects' visibility in a static one).
  add_test(NAME test_packaging COMMAND bash ${PROJECT_SOURCE_DIR}/tools/check_packaging.sh
                                       ${PROJECT_SOURCE_DIR}/include $<TARGET_FILE:deapfit>)
endif()
