/* DMA sweeps: the closed-form moduli against the time-domain QLV model's steady sinusoidal
 * response, the reader (units row, BOM, tan delta, kelvin, rad/s, shear) and its refusals with
 * file:line:column, and the pyvisco example sweep read in place. */
#include "deapfit/deapfit.h"
#include "dma_fixture.h"
#include "testutil.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>

/* =============================================================================================
 * (a) E'(w), E''(w) of deap_prony_moduli equal the QLV model's steady response to a small
 * sinusoidal strain, integrated by its own recursion (deap_qlv_stress) over many cycles. */

static void test_closed_form_vs_qlv(void **state) {
  (void)state;
  /* Yeoh at small strain: uniaxial P = 2 (l - l^-2) C10 + O(eps^2) = 6 C10 eps, so E_0 = 6 C10
   * and E_k = g_k E_0. Strain amplitude 1e-5: the O(eps^2) terms go to the harmonics 0 and 2w,
   * orthogonal to the fundamental over whole cycles, O(eps^3) is 1e-10 relative; 1 + eps keeps
   * eps to 1e-11 (a smaller amplitude loses it to rounding). */
  deap_material mat = {.C10 = 1e5,
                       .C20 = -1e3,
                       .C30 = 50,
                       .n_prony = 3,
                       .g = {0.3, 0.25, 0.2},
                       .tau = {0.05, 0.5, 2.5}};
  const double omega = 2.0, amp = 1e-5, e0 = 6 * mat.C10;
  const double period = 2 * M_PI / omega;
  /* transients die as exp(-t / 2.5 s): 40 cycles = 126 s = 50 tau_max, exp(-50) = 2e-22 */
  const size_t per = 40000, cycles = 40, n = per * cycles + 1;
  double *t = malloc(n * sizeof *t), *l = malloc(n * sizeof *l), *p = malloc(n * sizeof *p);
  assert_non_null(t), assert_non_null(l), assert_non_null(p);
  for (size_t i = 0; i < n; ++i) {
    t[i] = period * (double)i / (double)per;
    l[i] = 1 + amp * sin(omega * t[i]);
  }
  assert_int_equal(deap_qlv_stress(&mat, DEAP_MODE_UNIAXIAL, t, l, n, p, NULL), 0);
  /* the last 4 cycles projected on sin and cos (a uniform full-period sum is exact for the
   * fundamental); the recursion is exact for piecewise-linear input, whose fundamental is the
   * sinusoid's times sinc^2(w dt / 2) (2.1e-9 here), divided out */
  double ss = 0, sc = 0;
  const size_t from = n - 1 - 4 * per;
  for (size_t i = from; i < n - 1; ++i) {
    ss += p[i] * sin(omega * t[i]);
    sc += p[i] * cos(omega * t[i]);
  }
  const double h = omega * period / (double)per / 2, sinc2 = pow(sin(h) / h, 2);
  const double storage_td = 2 * ss / (double)(4 * per) / amp / sinc2;
  const double loss_td = 2 * sc / (double)(4 * per) / amp / sinc2;
  double e[3], storage, loss;
  for (int k = 0; k < 3; ++k) e[k] = mat.g[k] * e0;
  deap_prony_moduli(deap_material_g_inf(&mat) * e0, 3, e, mat.tau, omega, &storage, &loss);
  const double mag = hypot(storage, loss);
  if (fabs(storage_td - storage) > 1e-8 * mag || fabs(loss_td - loss) > 1e-8 * mag)
    fail_msg("E' %.12g vs QLV %.12g, E'' %.12g vs QLV %.12g (rel %.3g, %.3g)", storage, storage_td,
             loss, loss_td, fabs(storage_td - storage) / mag, fabs(loss_td - loss) / mag);
  /* the limits: E'(0) = E_inf, E'(inf) = E_0 */
  deap_prony_moduli(deap_material_g_inf(&mat) * e0, 3, e, mat.tau, 1e-12, &storage, &loss);
  TU_ASSERT_REL(storage, deap_material_g_inf(&mat) * e0, 1e-12, "E'(0)");
  deap_prony_moduli(deap_material_g_inf(&mat) * e0, 3, e, mat.tau, 1e12, &storage, &loss);
  TU_ASSERT_REL(storage, e0, 1e-10, "E'(inf)");
  free(t), free(l), free(p);
}

/* =============================================================================================
 * The reader. */

static void test_read_forms(void **state) {
  tu_dir_fixture *fx = *state;
  deap_error err;
  deap_dma_sweep *s = NULL;
  /* BOM, units row, MPa: the pyvisco layout */
  const char *path = TU_WRITE(fx, "a.csv",
                              "\xef\xbb\xbf"
                              "f,E_stor,E_loss,T,Set\r\nHz, MPa, MPa, C, -\r\n"
                              "0.1,10,1,20,0\r\n1,11,2,20,0\r\n10,12,3,20.2,0\r\n100,13,4,20,0\r\n"
                              "0.1,5,1,40,1\r\n1,6,2,40,1\r\n10,7,3,40,1\r\n100,8,4,40,1\r\n");
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  assert_int_equal(s->n, 8);
  assert_int_equal(s->n_groups, 2);
  assert_int_equal(s->shear, 0);
  assert_true(s->storage_pa[1] == 11e6 && s->loss_pa[3] == 4e6 && s->frequency_hz[2] == 10);
  assert_int_equal(s->line[0], 3);
  TU_ASSERT_REL(s->group_temperature_c[0], 20.05, 1e-12, "mean temperature of set 0");
  assert_non_null(strstr(s->notes, "units row"));
  deap_dma_sweep_free(s);
  /* tan delta with the storage modulus, kelvin, rad/s, brackets, shear, ';' and decimal comma,
   * no set column (groups by temperature) */
  path = TU_WRITE(fx, "b.csv",
                  "# a comment\nomega [rad/s];G' [kPa];tan delta;T [K]\n"
                  "6,2831853;100;0,5;300\n62,831853;110;0,5;300\n"
                  "628,31853;120;0,5;300\n6283,1853;130;0,5;300\n");
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  assert_int_equal(s->shear, 1);
  assert_int_equal(s->n_groups, 1);
  TU_ASSERT_REL(s->frequency_hz[0], 1.0, 1e-7, "rad/s to Hz");
  TU_ASSERT_REL(s->loss_pa[1], 55e3, 1e-15, "G'' = G' tan delta");
  TU_ASSERT_REL(s->temperature_c[0], 300 - 273.15, 1e-15, "K to C");
  deap_dma_sweep_free(s);
  /* loss modulus with tan delta gives the storage modulus */
  path = TU_WRITE(fx, "c.csv",
                  "freq [Hz],E'' [Pa],tand,temp [C]\n1,10,0.5,0\n2,10,0.5,0\n"
                  "3,10,0.5,0\n4,10,0.25,0\n");
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  TU_ASSERT_REL(s->storage_pa[3], 40, 1e-15, "E' = E'' / tan delta");
  deap_dma_sweep_free(s);
}

/* Bad files: each refused with its status and the exact line and column. */
static void test_read_refusals(void **state) {
  tu_dir_fixture *fx = *state;
  static const struct {
    const char *name, *text;
    int code;
    long line, column;
    const char *what;
  } cases[] = {
      {"nounit", "f,E_stor,E_loss,T\n1,2,3,4\n", DEAP_EUNITS, 2, 2, "no unit"},
      {"badunit", "f,E_stor,E_loss,T\nHz,MPa,furlong,C\n1,2,3,4\n", DEAP_EUNITS, 2, 3,
       "unknown unit"},
      {"badfreq", "f [kHz],E_stor [MPa],E_loss [MPa],T [C]\n1,2,3,4\n", 0, 0, 0, NULL},
      {"text", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,3,4\n2,x,3,4\n", DEAP_EPARSE, 4, 2,
       "not a finite number"},
      {"negative", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,3,4\n-2,2,3,4\n", DEAP_EDATA, 4, 1, "> 0"},
      {"zero loss", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,0,4\n", DEAP_EDATA, 3, 3, "> 0"},
      {"short", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,3\n", DEAP_EPARSE, 3, 4, "missing field"},
      {"no loss", "f,E_stor,T\nHz,MPa,C\n1,2,3\n", DEAP_EPARSE, 1, 0, "storage and loss"},
      {"no temp", "f,E_stor,E_loss\nHz,MPa,MPa\n1,2,3\n", DEAP_EPARSE, 1, 0, "temperature"},
      {"quote", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,\"2,3,4\n", DEAP_EPARSE, 3, 2, "unterminated"},
      {"cold", "f,E_stor,E_loss,T [K]\nHz,MPa,MPa,K\n1,2,3,-4\n", DEAP_EDATA, 3, 4,
       "absolute zero"},
      {"few", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,3,4\n2,2,3,4\n3,2,3,4\n", DEAP_EDATA, 3, 1,
       "at least 4"},
      {"mixed", "f,E_stor,G'',T\nHz,MPa,MPa,C\n1,2,3,4\n", DEAP_EPARSE, 1, 3, "mixed"},
      {"empty", "# nothing\n\n", DEAP_EPARSE, 2, 0, "empty"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
    if (!cases[i].what) continue;
    const char *path = tu_write_file(fx, "bad.csv", cases[i].text, strlen(cases[i].text));
    deap_error err;
    deap_dma_sweep *s = (deap_dma_sweep *)1;
    const int rc = deap_dma_read(path, &s, &err);
    if (rc != cases[i].code || err.line != cases[i].line || err.column != cases[i].column ||
        !strstr(err.message, cases[i].what) || s != NULL || strcmp(err.file, path))
      fail_msg("%s: got %d at %ld:%ld '%s', expected %d at %ld:%ld '%s'", cases[i].name, rc,
               err.line, err.column, err.message, cases[i].code, cases[i].line, cases[i].column,
               cases[i].what);
  }
  deap_error err;
  deap_dma_sweep *s = NULL;
  assert_int_equal(deap_dma_read("/nonexistent/dma.csv", &s, &err), DEAP_EIO);
  assert_null(s);
}

/* Neighbouring temperatures whose moduli never meet: a warning names them; a reference
 * temperature not in the sweep is refused. */
static void test_fit_no_overlap(void **state) {
  tu_dir_fixture *fx = *state;
  const char *path = TU_WRITE(fx, "gap.csv",
                              "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n"
                              "1,10,1,20\n2,11,1.1,20\n3,12,1.2,20\n4,13,1.3,20\n"
                              "1,1,1,40\n1.1,1.1,1.1,40\n1.2,1.2,1.2,40\n1.3,1.3,1.3,40\n");
  deap_dma_sweep *s = NULL;
  deap_error err;
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  deap_dma_result *r = calloc(1, sizeof *r);
  deap_dma_options o = deap_dma_default_options();
  o.prony_terms = 1;
  assert_int_equal(deap_dma_fit(s, &o, r, &err), 0);
  assert_non_null(strstr(
      r->warnings, "superpose poorly (RMS decades of log E', log E'' in their overlap): 20/40 C"));
  o.reference_c = 30; /* not one of the sweep's */
  assert_int_equal(deap_dma_fit(s, &o, r, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "not one of"));
  free(r);
  deap_dma_sweep_free(s);
}

/* =============================================================================================
 * (c) The pyvisco example (a real sweep at 21 temperatures, -50 to 100 C), read in place. */

static void test_pyvisco(void **state) {
  (void)state;
  char buf[1024];
  const char *path = tu_shared_data("pyvisco-dma/freq_user_raw.csv", buf, sizeof buf);
  if (!path) {
    print_message("../shared/data absent: pyvisco sweep skipped\n");
    skip();
  }
  deap_dma_sweep *s = NULL;
  deap_error err;
  assert_int_equal(deap_dma_read(path, &s, &err), 0);
  assert_int_equal(s->n, 210);
  assert_int_equal(s->n_groups, 21);
  TU_ASSERT_REL(s->storage_pa[0], 8097.175545e6, 1e-15, "first E' (MPa to Pa)");
  deap_dma_result *r = calloc(1, sizeof *r);
  assert_int_equal(deap_dma_fit(s, NULL, r, &err), 0);
  TU_ASSERT_REL(r->reference_c, s->group_temperature_c[10], 1e-15, "the middle temperature");
  for (size_t t = 1; t < r->n_temps; ++t) {
    if (!(r->log10_aT[t] < r->log10_aT[t - 1]) ||
        !(r->overlap_log10_aT[t] < r->overlap_log10_aT[t - 1]))
      fail_msg("shifts not decreasing in T at %g C: %g after %g (overlap %g after %g)",
               r->temperature_c[t], r->log10_aT[t], r->log10_aT[t - 1], r->overlap_log10_aT[t],
               r->overlap_log10_aT[t - 1]);
  }
  /* the series brackets the data: E_inf at most the lowest E' measured (100 C, 0.1 Hz), E_0 at
   * least the highest (-50 C, 100 Hz), each to the fit's error */
  double lo = INFINITY, hi = 0;
  for (size_t i = 0; i < s->n; ++i)
    lo = fmin(lo, s->storage_pa[i]), hi = fmax(hi, s->storage_pa[i]);
  if (!(r->e_inf <= 1.1 * lo && r->e0 >= 0.9 * hi))
    fail_msg("E_inf %g MPa against min E' %g MPa, E_0 %g MPa against max E' %g MPa", r->e_inf / 1e6,
             lo / 1e6, r->e0 / 1e6, hi / 1e6);
  /* the master curve within 6 % RMS in E' and 15 % in E'' (its E'' has an instrument rise at
   * 100 Hz and a glassy plateau that does not superpose: the warnings say so) */
  if (!(r->storage_rms_pct < 6 && r->loss_rms_pct < 15))
    fail_msg("master curve error E' %g %%, E'' %g %%", r->storage_rms_pct, r->loss_rms_pct);
  assert_non_null(strstr(r->warnings, "superpose poorly"));
  /* WLF and Arrhenius are both reported; neither follows these shifts within their errors */
  assert_true(isfinite(r->wlf_C1) && isfinite(r->arrhenius_Ea) && r->arrhenius_Ea > 0);
  assert_non_null(strstr(r->warnings, "do not follow WLF"));
  assert_true(r->n_terms >= 8);
  free(r);
  deap_dma_sweep_free(s);
}

/* =============================================================================================
 * The command: -o writes temperature.reference_C, the shift function and
 * temperature.shift_factors as {"temperature_C", "log10_aT"}; a bad file exits 3 naming
 * file:line:column and writes nothing. */

static void test_cli(void **state) {
  tu_dir_fixture *fx = *state;
  char sweep[1100], out[1100], cmd[4096], text[8192];
  snprintf(sweep, sizeof sweep, "%s/sweep.csv", fx->dir);
  snprintf(out, sizeof out, "%s/out.json", fx->dir);
  assert_int_equal(df_write(sweep, 3, 0.01), 0);
  snprintf(cmd, sizeof cmd, "'%s' dma '%s' --prony-terms 4 -o '%s'", DEAP_CLI, sweep, out);
  if (tu_run(cmd, text, sizeof text) != 0) fail_msg("%s", text);
  assert_non_null(strstr(text, "Reference temperature 30 C"));
  json_error_t jerr;
  json_t *root = json_load_file(out, 0, &jerr);
  assert_non_null(root);
  json_t *t = json_object_get(root, "temperature");
  assert_true(json_real_value(json_object_get(t, "reference_C")) == 30);
  json_t *wlf = json_object_get(t, "shift_function");
  assert_string_equal(json_string_value(json_object_get(wlf, "type")), "WLF");
  TU_ASSERT_REL(json_real_value(json_object_get(json_object_get(wlf, "C1"), "value")), df_c1, 0.05,
                "C1 in the file");
  json_t *list = json_object_get(t, "shift_factors");
  assert_int_equal(json_array_size(list), DF_TEMPS);
  for (size_t i = 0; i < DF_TEMPS; ++i) {
    json_t *e = json_array_get(list, i);
    const double T = json_real_value(json_object_get(e, "temperature_C"));
    assert_true(T == df_temperature((int)i));
    if (fabs(json_real_value(json_object_get(e, "log10_aT")) - df_log10_aT(T)) > 0.05)
      fail_msg("log10_aT at %g C in the file", T);
  }
  assert_int_equal(json_array_size(json_object_get(json_object_get(root, "prony"), "terms")), 4);
  json_decref(root);
  /* a bad file */
  const char *bad = TU_WRITE(fx, "bad.csv", "f,E_stor,E_loss,T\nHz,MPa,MPa,C\n1,2,x,4\n");
  snprintf(out, sizeof out, "%s/none.json", fx->dir);
  snprintf(cmd, sizeof cmd, "'%s' dma '%s' -o '%s'", DEAP_CLI, bad, out);
  assert_int_equal(tu_run(cmd, text, sizeof text), 3);
  char where[1200];
  snprintf(where, sizeof where, "%s:3:3", bad);
  if (!strstr(text, where)) fail_msg("no %s in: %s", where, text);
  char *none = tu_read_file(out);
  assert_null(none);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_closed_form_vs_qlv),
      cmocka_unit_test_setup_teardown(test_read_forms, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_read_refusals, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_fit_no_overlap, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test(test_pyvisco),
      cmocka_unit_test_setup_teardown(test_cli, tu_dir_setup, tu_dir_teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
