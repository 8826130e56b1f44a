/* The exported Abaqus card in a real FE code: CalculiX (ccx) runs a one-element uniaxial test
 * (C3D8, NLGEOM, static, displacement-controlled to stretch 3) of the material that
 * `deapfit export` wrote, *INCLUDE'd unchanged; the nominal stress (reaction force / undeformed
 * area) must be the closed-form incompressible Yeoh stress 2 (l - l^-2) W'(I1) within 1 %, in SI
 * and in mm-N-s. CalculiX has no Prony viscoelasticity (it skips that card with a warning), so
 * the instantaneous constants are what it tests; and what the card says CalculiX does with it is
 * what it does: "Card image cannot be interpreted" for MODULI= and *VISCOELASTIC, exit 0, the
 * purely elastic instantaneous stress (the relaxed one would be g_inf times it). Skipped, with a
 * message, when ccx is absent. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/deapfit.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SAMPLE_PARAMS DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic/truth-params.json"
#define STRETCH       3.0

/* The one-element deck: a cube of side a (m in SI, mm in mm-N-s), symmetry planes x = y = z = 0,
 * the face x = a moved by (STRETCH - 1) a. */
static void write_deck(const char *path, double a) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "*HEADING\ndeapfit export: one-element uniaxial test\n*NODE\n");
  const int xyz[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                         {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  for (int i = 0; i < 8; i++)
    fprintf(f, "%d, %.17g, %.17g, %.17g\n", i + 1, a * xyz[i][0], a * xyz[i][1], a * xyz[i][2]);
  fprintf(f,
          "*ELEMENT, TYPE=C3D8, ELSET=EALL\n1, 1, 2, 3, 4, 5, 6, 7, 8\n"
          "*NSET, NSET=XMIN\n1, 4, 5, 8\n*NSET, NSET=XMAX\n2, 3, 6, 7\n"
          "*NSET, NSET=YMIN\n1, 2, 5, 6\n*NSET, NSET=ZMIN\n1, 2, 3, 4\n"
          "*INCLUDE, INPUT=material.inp\n"
          "*SOLID SECTION, ELSET=EALL, MATERIAL=DEAPFIT\n"
          "*STEP, NLGEOM, INC=1000\n*STATIC\n0.02, 1.0, 1e-6, 0.05\n"
          "*BOUNDARY\nXMIN, 1, 1, 0\nYMIN, 2, 2, 0\nZMIN, 3, 3, 0\nXMAX, 1, 1, %.17g\n"
          "*NODE PRINT, NSET=XMAX, TOTALS=ONLY\nRF\n*END STEP\n",
          (STRETCH - 1) * a);
  assert_int_equal(fclose(f), 0);
}

/* The x reaction force of the last "total force" block of the .dat file. */
static double last_total_fx(const char *dat) {
  const char *s = NULL;
  for (const char *p = strstr(dat, "total force"); p; p = strstr(p + 1, "total force")) s = p;
  if (!s) return NAN;
  s = strchr(s, '\n');
  return s ? strtod(s + 1, NULL) : NAN;
}

/* Export with the CLI in units, run ccx, return the nominal stress in Pa; *log_out (may be NULL)
 * receives ccx's log and *card_out (may be NULL) the card (both malloc'ed). */
static double ccx_nominal_stress(const char *units, double side, double force_to_N,
                                 double side_to_m, char **log_out, char **card_out) {
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[16384], path[1024];
  snprintf(cmd, sizeof cmd, "'%s' export --format abaqus --units %s '%s' -o '%s/material.inp'",
           DEAP_CLI, units, SAMPLE_PARAMS, dir);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("export failed: %s", out);
  snprintf(path, sizeof path, "%s/uni.inp", dir);
  write_deck(path, side);
  snprintf(cmd, sizeof cmd, "cd '%s' && ccx -i uni >ccx.log 2>&1", dir);
  const int rc = tu_run(cmd, out, sizeof out);
  snprintf(path, sizeof path, "%s/ccx.log", dir);
  char *log = tu_read_file(path);
  const int finished = log && strstr(log, "Job finished");
  if (rc != 0 || !finished) {
    const size_t n = log ? strlen(log) : 0;
    fail_msg("ccx failed (exit %d); end of its log: %s", rc,
             log ? log + (n > 1500 ? n - 1500 : 0) : "(none)");
  }
  if (log_out) *log_out = log;
  else free(log);
  snprintf(path, sizeof path, "%s/material.inp", dir);
  if (card_out) *card_out = tu_read_file(path);
  snprintf(path, sizeof path, "%s/uni.dat", dir);
  char *dat = tu_read_file(path);
  assert_non_null(dat);
  const double fx = last_total_fx(dat);
  free(dat);
  tu_rmtree(dir);
  free(dir);
  const double area_m2 = side * side_to_m * side * side_to_m;
  return fx * force_to_N / area_m2;
}

static int have_ccx(void) {
  char out[256];
  return tu_run("command -v ccx >/dev/null", out, sizeof out) == 0;
}

static void test_ccx_uniaxial(void **state) {
  (void)state;
  if (!have_ccx()) {
    fprintf(stderr, "test_export_ccx: SKIPPED: CalculiX (ccx) is not installed "
                    "(apt-get install calculix-ccx, or tools/setup.sh)\n");
    skip();
  }
  /* the closed form of the material in truth-params.json (C10, C20, C30 in Pa) */
  const double C10 = 35000, C20 = -250, C30 = 6, l = STRETCH;
  const double I1 = l * l + 2 / l, W1 = C10 + 2 * C20 * (I1 - 3) + 3 * C30 * (I1 - 3) * (I1 - 3);
  const double model = 2 * (l - 1 / (l * l)) * W1;
  const double C[3] = {C10, C20, C30};
  TU_ASSERT_REL(deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C, l, NULL, NULL), model, 1e-12,
                "deap_yeoh_stress vs closed form");
  /* SI: a 10 mm cube in m, forces in N; mm-N-s: the same cube in mm, forces in N */
  char *log = NULL, *card = NULL;
  const double si = ccx_nominal_stress("SI", 0.01, 1.0, 1.0, &log, &card);
  const double mm = ccx_nominal_stress("mm-N-s", 10.0, 1.0, 1e-3, NULL, NULL);
  const double mt = ccx_nominal_stress("mm-tonne-s", 10.0, 1.0, 1e-3, NULL, NULL);
  /* what the card says of CalculiX: the two cards refused with warnings, the run finished */
  assert_non_null(strstr(log, "parameter not recognized"));
  assert_non_null(strstr(log, "MODULI=INSTANTANEOUS"));
  const char *v = strstr(log, "*VISCOELASTIC,TIME=PRONY");
  if (!v || !strstr(log, "Card image cannot be inter"))
    fail_msg("ccx's log does not refuse *VISCOELASTIC:\n%.3000s", log);
  const double g_inf = 1 - 0.45 - 0.2 - 0.12; /* truth-params.json */
  char want[128];
  snprintf(want, sizeof want, "by 1/g_inf = %.4g", 1 / g_inf);
  if (!strstr(card, "it ignores MODULI=INSTANTANEOUS") || !strstr(card, "PURELY ELASTIC") ||
      !strstr(card, want))
    fail_msg("the card does not say what CalculiX ignores (%s):\n%s", want, card);
  free(log);
  free(card);
  printf("uniaxial nominal stress at stretch %.3g: model %.6g kPa, ccx SI %.6g kPa (%+.3f %%), "
         "ccx mm-N-s %.6g kPa (%+.3f %%), ccx mm-tonne-s %.6g kPa\n",
         l, model / 1e3, si / 1e3, 100 * (si / model - 1), mm / 1e3, 100 * (mm / model - 1),
         mt / 1e3);
  TU_ASSERT_REL(si, model, 0.01, "ccx (SI) vs model");
  TU_ASSERT_REL(mm, model, 0.01, "ccx (mm-N-s) vs model");
  TU_ASSERT_REL(mt, mm, 1e-9, "mm-tonne-s vs mm-N-s");
  /* elastic at the instantaneous constants, not relaxed (that would be g_inf = 0.23 of it) */
  assert_true(si > 0.9 * model);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_ccx_uniaxial)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
