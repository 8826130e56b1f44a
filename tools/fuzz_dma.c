/* Fuzz target for the DMA sweep reader (deap_dma_read on a buffer).
 *
 * Normal build (every tool in DEAP_TOOLS of CMakeLists.txt is an executable):
 * `fuzz_dma FILE...` reads each file and exits 0 unless the reader broke its contract (AFL-style
 * harness; crashes and sanitizer reports are the findings). Status codes are not findings.
 *
 * libFuzzer build and run (clang, ASan + UBSan, tests/corpus as seeds): tools/fuzz.sh, e.g.
 *   FUZZ_TARGETS=dma tools/fuzz.sh 600
 * test_fuzz_replay replays tests/corpus through this file's LLVMFuzzerTestOneInput in every
 * CTest build.
 */
#include "deapfit/dma.h"
#include "dma_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_driver.h"

/* Returns 0, or 1 if a result violates the reader's contract: on failure no sweep and a
 * terminated message; on success finite positive moduli and frequencies, temperatures above
 * absolute zero, increasing lines, groups that tile the rows with 4 rows or more each. */
static int check_dma(const char *label, const uint8_t *data, size_t size) {
  deap_dma_sweep *s = (deap_dma_sweep *)&s; /* must be overwritten */
  deap_error err;
  const int rc = deap__dma_parse_buffer(label, data, size, &s, &err);
  if (rc) return s != NULL || err.code != rc || !memchr(err.message, '\0', sizeof err.message);
  int bad = !s || s->n < 4 || s->n_groups < 1 || s->n_groups > DEAP_DMA_MAX_TEMPS ||
            s->group_start[0] != 0 || s->group_start[s->n_groups] != s->n;
  for (size_t i = 0; !bad && i < s->n; ++i)
    bad = !(s->frequency_hz[i] > 0 && isfinite(s->frequency_hz[i])) ||
          !(s->storage_pa[i] > 0 && isfinite(s->storage_pa[i])) ||
          !(s->loss_pa[i] > 0 && isfinite(s->loss_pa[i])) ||
          !(s->temperature_c[i] > -DEAP_ZERO_CELSIUS_K) ||
          (i > 0 && !(s->line[i] > s->line[i - 1]));
  for (size_t g = 0; !bad && g < s->n_groups; ++g)
    bad = s->group_start[g + 1] < s->group_start[g] + 4 || !isfinite(s->group_temperature_c[g]);
  deap_dma_sweep_free(s);
  return bad;
}

DEAP_FUZZ_ENTRY(check_dma, "fuzz.csv", "the DMA sweep reader")
