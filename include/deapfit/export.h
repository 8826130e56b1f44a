/* deapfit: DEAP_API marks every function of the public API. The library is compiled with hidden
 * visibility, so a shared libdeapfit exports exactly these; everything else (the deap_ helpers
 * shared between the library's modules) stays inside. */
#ifndef DEAPFIT_EXPORT_H
#define DEAPFIT_EXPORT_H

#if defined(_WIN32) || defined(__CYGWIN__)
#if !defined(DEAP_SHARED)
#define DEAP_API
#elif defined(DEAP_BUILDING_LIBRARY)
#define DEAP_API __declspec(dllexport)
#else
#define DEAP_API __declspec(dllimport)
#endif
#elif defined(__GNUC__) && __GNUC__ >= 4
#define DEAP_API __attribute__((visibility("default")))
#else
#define DEAP_API
#endif

#endif
