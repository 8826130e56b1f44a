/* Sweeps (placeholder until the sweep module lands). */
#include "deapfit/sim.h"
