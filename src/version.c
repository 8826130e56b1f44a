#include "deapfit/deapfit.h"

const char *deap_version(void) { return DEAP_VERSION; }
