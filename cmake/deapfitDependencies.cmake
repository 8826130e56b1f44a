# The libraries libdeapfit is built with, as imported targets, in DEAP_DEPENDENCIES. Read by the
# top-level CMakeLists.txt and, for a static libdeapfit, again by the installed deapfitConfig.cmake
# (which sets DEAP_WITH_CERES to what the library was built with).
include(CMakeFindDependencyMacro)
macro(deap_find_package name)
  if(CMAKE_FIND_PACKAGE_NAME) # inside find_package(deapfit): fail the way a package should
    find_dependency(${name})
  else()
    find_package(${name} REQUIRED)
  endif()
endmacro()

deap_find_package(PkgConfig)
foreach(dep GSL:gsl JANSSON:jansson CRYPTO:libcrypto)
  string(REPLACE ":" ";" dep ${dep})
  list(GET dep 0 prefix)
  list(GET dep 1 module)
  if(NOT TARGET PkgConfig::${prefix})
    pkg_check_modules(${prefix} REQUIRED IMPORTED_TARGET ${module})
  endif()
endforeach()

if(NOT TARGET deapfit::csv)
  find_library(DEAP_CSV_LIBRARY NAMES csv REQUIRED)
  find_path(DEAP_CSV_INCLUDE_DIR NAMES csv.h REQUIRED)
  add_library(deapfit::csv UNKNOWN IMPORTED)
  set_target_properties(deapfit::csv PROPERTIES IMPORTED_LOCATION ${DEAP_CSV_LIBRARY}
                        INTERFACE_INCLUDE_DIRECTORIES ${DEAP_CSV_INCLUDE_DIR})
endif()

set(THREADS_PREFER_PTHREAD_FLAG ON) # the reader hashes a chunk on a second thread
deap_find_package(Threads)
set(DEAP_DEPENDENCIES PkgConfig::GSL PkgConfig::JANSSON PkgConfig::CRYPTO deapfit::csv Threads::Threads m)
if(DEAP_WITH_CERES)
  deap_find_package(Ceres)
  list(APPEND DEAP_DEPENDENCIES Ceres::ceres)
endif()
