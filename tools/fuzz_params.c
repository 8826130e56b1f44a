/* Fuzz target for the parameter-file parser (deap_params_parse, schema deapfit.params/1).
 *
 * Normal build (every tool in DEAP_TOOLS of CMakeLists.txt is an executable):
 * `fuzz_params FILE...` parses each file and exits 0 unless the parser broke its contract (AFL-style harness; crashes and sanitizer
 * reports are the findings). Refusing a file is not a finding.
 *
 * Contract checked: a refusal sets err.code to the returned status with a terminated message; an
 * accepted file has a finite C10, 0 <= n_prony <= DEAP_MAX_PRONY, g_k >= 0, tau_k > 0,
 * sum g_k <= 1 + 1e-9, n_fit_params <= DEAP_MAX_FIT_PARAMS and terminated strings; and what it
 * read survives deap_params_to_json -> deap_params_parse with the material bit for bit.
 *
 * libFuzzer build and run (clang, ASan + UBSan, tests/corpus as seeds): tools/fuzz.sh, e.g.
 *   FUZZ_TARGETS=params tools/fuzz.sh 600
 * which lists the sources this target is built from; test_fuzz_replay replays tests/corpus through
 * this file's LLVMFuzzerTestOneInput in every CTest build.
 */
#include "deapfit/params.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_driver.h"
#include "params_internal.h"

static int terminated(const char *s, size_t n) { return memchr(s, '\0', n) != NULL; }

static int same_double(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* Returns 0, or 1 if a result violates the parser's contract. */
static int check_accepted(const deap_params *p) {
  const deap_material *m = &p->material;
  if (!isfinite(m->C10)) return 1;
  if (m->n_prony < 0 || m->n_prony > DEAP_MAX_PRONY) return 1;
  double gsum = 0;
  for (int k = 0; k < m->n_prony; k++) {
    if (!(m->g[k] >= 0) || !(m->tau[k] > 0)) return 1;
    gsum += m->g[k];
  }
  if (gsum > 1 + 1e-9) return 1;
  if (p->n_fit_params > DEAP_MAX_FIT_PARAMS) return 1;
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!terminated(p->names[i], sizeof p->names[i])) return 1;
  if (!terminated(p->backend, sizeof p->backend) || !terminated(p->termination, sizeof p->termination))
    return 1;
  return 0;
}

/* What was accepted is written and read back; the material must come back unchanged. */
static int check_round_trip(const deap_params *p) {
  char *text = deap_params_to_json(p);
  if (!text) return 0; /* out of memory is not a contract breach */
  deap_params *q = malloc(sizeof *q);
  if (!q) {
    free(text);
    return 0;
  }
  deap_error err;
  int bad = 0;
  if (deap_params_parse(text, "round-trip", q, &err) != 0) {
    fprintf(stderr, "fuzz_params: own output refused: %s\n", err.message);
    bad = 1;
  } else {
    const deap_material *a = &p->material, *b = &q->material;
    bad = !same_double(a->C10, b->C10) || !same_double(a->C20, b->C20) ||
          !same_double(a->C30, b->C30) || a->n_prony != b->n_prony;
    for (int k = 0; !bad && k < a->n_prony; k++)
      bad = !same_double(a->g[k], b->g[k]) || !same_double(a->tau[k], b->tau[k]);
    if (bad) fprintf(stderr, "fuzz_params: material changed in the round trip\n");
  }
  free(q);
  free(text);
  return bad;
}

static int check_text(const char *label, const char *text) {
  deap_params *p = malloc(sizeof *p);
  if (!p) return 0;
  deap_error err;
  memset(&err, 0x5a, sizeof err); /* the parser must leave a terminated message on failure */
  int bad = 0;
  int rc = deap_params_parse(text, label, p, &err);
  if (rc) {
    bad = rc < 0 || err.code != rc || !terminated(err.message, sizeof err.message) ||
          !terminated(err.file, sizeof err.file);
  } else {
    bad = check_accepted(p) || check_round_trip(p);
  }
  free(p);
  return bad;
}

DEAP_FUZZ_TEXT_CHECK(check_bytes, check_text)

DEAP_FUZZ_ENTRY(check_bytes, "fuzz.json", "the parameter-file parser")
