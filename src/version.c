/* The library version (deapfit/version.h), to compare with the header a caller compiled with. */
#include "deapfit/version.h"

const char *deap_version(void) { return DEAP_VERSION_STRING; }
