/* Fuzz target for the CSV test-file reader.
 *
 * Normal build (every tool in DEAP_TOOLS of CMakeLists.txt is an executable):
 * `fuzz_record FILE...` reads each file with several option sets and exits 0 unless the reader broke its contract (AFL-style
 * harness; crashes and sanitizer reports are the findings). Status codes are not findings.
 *
 * libFuzzer build and run (clang, ASan + UBSan, tests/corpus as seeds): tools/fuzz.sh, e.g.
 *   FUZZ_TARGETS=record tools/fuzz.sh 600
 * which lists the sources this target is built from; test_fuzz_replay replays tests/corpus through
 * this file's LLVMFuzzerTestOneInput in every CTest build.
 */
#include "deapfit/record.h"
#include "record_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_driver.h"

/* Returns 0, or 1 if a result violates the reader's contract. */
static int check_one(const char *label, const unsigned char *data, size_t size,
                     const deap_read_options *opt) {
  deap_record *rec = (deap_record *)&rec; /* must be overwritten */
  deap_error err;
  int rc = deap__record_parse_buffer(label, data, size, opt, &rec, &err);
  if (rc) {
    if (rec != NULL || err.code != rc || !memchr(err.message, '\0', sizeof err.message))
      return 1;
    return 0;
  }
  if (!rec || rec->n < 4 || !rec->stress || !rec->line) return 1;
  for (size_t i = 0; i < rec->n; ++i) {
    if (!isfinite(rec->stress[i])) return 1;
    if (rec->stretch && !(rec->stretch[i] > 0)) return 1;
    if (rec->time && i > 0 && !(rec->time[i] > rec->time[i - 1])) return 1;
    if (i > 0 && !(rec->line[i] > rec->line[i - 1])) return 1;
  }
  if (rec->peak_index >= rec->n) return 1;
  deap_record_free(rec);
  return 0;
}

static int check_all(const char *label, const uint8_t *data, size_t size) {
  deap_read_options opt = deap_read_default_options();
  int bad = check_one(label, data, size, &opt);
  opt.gauge_length_m = 0.080;
  opt.area_m2 = 22e-6;
  bad |= check_one(label, data, size, &opt);
  opt.kind = DEAP_TEST_RELAXATION;
  bad |= check_one(label, data, size, &opt);
  opt.allow_nonrelaxing = 1;
  opt.allow_compression = 1;
  opt.columns = "time[s],displacement[mm],force[N]";
  bad |= check_one(label, data, size, &opt);
  return bad;
}

DEAP_FUZZ_ENTRY(check_all, "fuzz.csv", "the CSV reader")
