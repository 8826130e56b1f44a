/* The CSV test-file reader: the real Zhao files against an independent sscanf parse of their
 * text, and format variants written to temporary files with values whose SI conversion is
 * exact in binary floating point. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/record.h"

#include <dirent.h>
#include <locale.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* skip() with the reason in the test log */
#define skip_msg(why)                                                                          \
  do {                                                                                         \
    print_message("skipped: %s\n", (why));                                                     \
    skip();                                                                                    \
  } while (0)

#define ZHAO_GAUGE_M 0.080 /* publisher's L0 = 80 mm */
#define ZHAO_AREA_M2 22e-6 /* publisher's A0 = 22 mm^2 */

/* ------------------------------------------------------------------ oracle for Zhao files */

typedef struct oracle {
  size_t rows;
  double first[3], last[3]; /* time s, displacement mm, force N as written */
  long first_line, last_line;
  double max_disp;
  size_t max_index;
  int header_gbk; /* header bytes are not ASCII/UTF-8 (first byte 0xCA = GBK 时) */
} oracle;

/* Independent parse: drop quotes and CR, sscanf three numbers. */
static void oracle_read(const char *path, oracle *o) {
  memset(o, 0, sizeof *o);
  o->max_disp = -INFINITY;
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  char buf[512];
  long lineno = 0;
  while (fgets(buf, sizeof buf, f)) {
    ++lineno;
    char clean[512];
    size_t w = 0;
    for (char *p = buf; *p && w + 1 < sizeof clean; ++p)
      if (*p != '"' && *p != '\r' && *p != '\n') clean[w++] = *p;
    clean[w] = '\0';
    if ((unsigned char)clean[0] == 0xCA) o->header_gbk = 1;
    double t, d, F;
    char extra;
    if (sscanf(clean, "%lf,%lf,%lf%c", &t, &d, &F, &extra) != 3) continue;
    if (o->rows == 0) {
      o->first[0] = t, o->first[1] = d, o->first[2] = F;
      o->first_line = lineno;
    }
    o->last[0] = t, o->last[1] = d, o->last[2] = F;
    o->last_line = lineno;
    if (d > o->max_disp) o->max_disp = d, o->max_index = o->rows;
    o->rows++;
  }
  fclose(f);
}

static void check_against_oracle(const char *path, const char *name, deap_test_kind kind) {
  oracle o;
  oracle_read(path, &o);
  deap_read_options opt = deap_read_default_options();
  opt.kind = kind;
  opt.gauge_length_m = ZHAO_GAUGE_M;
  opt.area_m2 = ZHAO_AREA_M2;
  deap_record *rec = NULL;
  deap_error err;
  int rc = deap_record_read(path, &opt, &rec, &err);
  char msg[2048];
  if (rc) fail_msg("%s: %s", name, deap_error_format(&err, msg, sizeof msg));
  assert_non_null(rec);
  if (rec->n != o.rows) fail_msg("%s: %zu rows, the text has %zu", name, rec->n, o.rows);
  assert_int_equal(rec->line[0], o.first_line);
  assert_int_equal(rec->line[rec->n - 1], o.last_line);
  assert_non_null(rec->time);
  assert_non_null(rec->stretch);
  assert_true(rec->time[0] == o.first[0]);
  assert_true(rec->time[rec->n - 1] == o.last[0]);
  char what[256];
  snprintf(what, sizeof what, "%s first stretch", name);
  TU_ASSERT_REL(rec->stretch[0], 1.0 + o.first[1] / 80.0, 1e-14, what);
  snprintf(what, sizeof what, "%s last stretch", name);
  TU_ASSERT_REL(rec->stretch[rec->n - 1], 1.0 + o.last[1] / 80.0, 1e-14, what);
  snprintf(what, sizeof what, "%s first stress", name);
  if (o.first[2] == 0) assert_true(rec->stress[0] == 0);
  else TU_ASSERT_REL(rec->stress[0], o.first[2] * 1e6 / 22.0, 1e-14, what);
  snprintf(what, sizeof what, "%s last stress", name);
  TU_ASSERT_REL(rec->stress[rec->n - 1], o.last[2] * 1e6 / 22.0, 1e-14, what);
  /* tiny negative initial forces (load-cell offset) are data, kept as they are */
  if (o.first[2] < 0) assert_true(rec->stress[0] < 0);
  snprintf(what, sizeof what, "%s peak stretch", name);
  TU_ASSERT_REL(rec->peak_stretch, 1.0 + o.max_disp / 80.0, 1e-14, what);
  assert_int_equal(rec->peak_index, o.max_index);
  for (size_t i = 1; i < rec->n; ++i) assert_true(rec->time[i] > rec->time[i - 1]);
  if (o.header_gbk && !strstr(rec->notes, "header in GBK"))
    fail_msg("%s: notes '%s' do not mention the GBK header", name, rec->notes);
  if (!o.header_gbk && strstr(rec->notes, "GBK"))
    fail_msg("%s: UTF-8 header reported as GBK: '%s'", name, rec->notes);
  if (!strstr(rec->notes, "units row used"))
    fail_msg("%s: notes '%s' do not mention the units row", name, rec->notes);
  if (strcmp(name, "0d05_2d5_2.csv") != 0 && strstr(rec->notes, "file name suggests"))
    fail_msg("%s: unexpected name note '%s'", name, rec->notes);
  char hex[65];
  assert_int_equal(deap_sha256_file(path, hex, &err), 0);
  assert_string_equal(hex, rec->sha256);
  deap_record_free(rec);
}

static int zhao_dir(const char *sub, deap_test_kind kind) {
  char buf[1024];
  const char *dir = tu_shared_data(sub, buf, sizeof buf);
  if (!dir) return -1;
  DIR *d = opendir(dir);
  assert_non_null(d);
  int count = 0;
  struct dirent *ent;
  while ((ent = readdir(d))) {
    size_t len = strlen(ent->d_name);
    if (len < 5 || strcmp(ent->d_name + len - 4, ".csv") != 0) continue;
    char path[2048];
    snprintf(path, sizeof path, "%s/%s", dir, ent->d_name);
    check_against_oracle(path, ent->d_name, kind);
    ++count;
  }
  closedir(d);
  return count;
}

static void test_zhao_uniaxial(void **state) {
  (void)state;
  int n = zhao_dir("vhb4910-zhao/uniaxial-loading-unloading", DEAP_TEST_TENSILE);
  if (n < 0) skip_msg("../shared/data/vhb4910-zhao absent: real-file test skipped");
  assert_true(n >= 8);
}

static void test_zhao_relaxation(void **state) {
  (void)state;
  int n = zhao_dir("vhb4910-zhao/single-step-relaxation", DEAP_TEST_RELAXATION);
  if (n < 0) skip_msg("../shared/data/vhb4910-zhao absent: real-file test skipped");
  assert_true(n >= 5);
}

/* The publisher's name says stretch 2.5; the data peak at 80.2 mm (stretch ~2.0). */
static void test_zhao_mislabelled(void **state) {
  (void)state;
  char buf[1024];
  const char *path =
      tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading/0d05_2d5_2.csv", buf, sizeof buf);
  if (!path) skip_msg("../shared/data/vhb4910-zhao absent: real-file test skipped");
  deap_read_options opt = deap_read_default_options();
  opt.gauge_length_m = ZHAO_GAUGE_M;
  opt.area_m2 = ZHAO_AREA_M2;
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_read(path, &opt, &rec, &err), 0);
  assert_true(fabs(rec->peak_stretch - (1.0 + 80.2 / 80.0)) < 1e-3);
  if (!strstr(rec->notes, "peak stretch 2.003 (file name suggests 2.5)"))
    fail_msg("notes: '%s'", rec->notes);
  deap_record_free(rec);
}

/* Same files without geometry: the error names the options needed. */
static void test_zhao_needs_geometry(void **state) {
  (void)state;
  char buf[1024];
  const char *path =
      tu_shared_data("vhb4910-zhao/uniaxial-loading-unloading/0d01_1d5.csv", buf, sizeof buf);
  if (!path) skip_msg("../shared/data/vhb4910-zhao absent: real-file test skipped");
  deap_read_options opt = deap_read_default_options();
  deap_record *rec = (deap_record *)1;
  deap_error err;
  assert_int_equal(deap_record_read(path, &opt, &rec, &err), DEAP_EINVAL);
  assert_null(rec);
  assert_non_null(strstr(err.message, "option gauge_length_m"));
  assert_non_null(strstr(err.message, "option area_m2"));
  assert_int_equal(err.line, 2); /* line 1 is blank, the GBK header is line 2 */
  assert_int_equal(err.column, 2);
  assert_string_equal(err.column_name, "\xe4\xbd\x8d\xe7\xa7\xbb"); /* 位移, as UTF-8 */
  opt.gauge_length_m = ZHAO_GAUGE_M;
  assert_int_equal(deap_record_read(path, &opt, &rec, &err), DEAP_EINVAL);
  assert_null(strstr(err.message, "gauge_length_m"));
  assert_non_null(strstr(err.message, "option area_m2"));
  assert_int_equal(err.column, 3);
}

/* ------------------------------------------------------------------ format variants */

static void test_semicolon_decimal_comma_bom(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "semi.csv",
                        "\xef\xbb\xbf# exported 2024-01-01; operator X\r\n"
                        "\r\n"
                        "Time [ms];Strain [%];Stress [kPa]\r\n"
                        "0;0;0\r\n"
                        "250;10,5;1,5\r\n"
                        "   \r\n"
                        "# pause\r\n"
                        "\"500\";\"20\";\"3\"\r\n"
                        "750;3,0e1;4,25\r\n");
  deap_record *rec = tu_read_record(p, NULL);
  assert_int_equal(rec->n, 4);
  const double t[4] = {0, 0.25, 0.5, 0.75};
  const double s[4] = {1.0, 1.0 + 10.5 / 100.0, 1.0 + 20.0 / 100.0, 1.0 + 30.0 / 100.0};
  const double P[4] = {0, 1500, 3000, 4250};
  const long line[4] = {4, 5, 8, 9};
  for (int i = 0; i < 4; ++i) {
    assert_true(rec->time[i] == t[i]);
    assert_true(rec->stretch[i] == s[i]);
    assert_true(rec->stress[i] == P[i]);
    assert_int_equal(rec->line[i], line[i]);
  }
  assert_non_null(strstr(rec->notes, "byte order mark"));
  assert_non_null(strstr(rec->notes, "2 comment lines skipped"));
  assert_true(rec->peak_stretch == 1.3);
  assert_int_equal(rec->peak_index, 3);
  deap_record_free(rec);
}

static void test_units_parentheses_tab(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "tab.csv",
                        "TIME (min)\t\xce\xbb\tstress (MPa)\n"
                        " 0\t1 \t0\n"
                        "0.5\t1.5\t0.25\n"
                        "1\t2\t0.5\n"
                        "1.5\t2.5\t1e0\n");
  deap_record *rec = tu_read_record(p, NULL);
  assert_int_equal(rec->n, 4);
  assert_true(rec->time[1] == 30.0 && rec->time[3] == 90.0);
  assert_true(rec->stretch[3] == 2.5);
  assert_true(rec->stress[1] == 250000.0 && rec->stress[3] == 1e6);
  assert_non_null(strstr(rec->notes, "tab-delimited"));
  deap_record_free(rec);
}

static void test_strain_fraction_and_nmm2(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "frac.csv",
                        "strain [-],stress [N/mm^2]\n"
                        "0,0\n0.25,0.5\n0.5,1\n1,2\n");
  deap_record *rec = tu_read_record(p, NULL);
  assert_null(rec->time);
  assert_true(rec->stretch[1] == 1.25 && rec->stretch[3] == 2.0);
  assert_true(rec->stress[1] == 500000.0 && rec->stress[3] == 2e6);
  deap_record_free(rec);
}

static void test_length_force_units_with_geometry(void **state) {
  tu_dir_fixture *fx = *state;
  deap_read_options opt = deap_read_default_options();
  opt.gauge_length_m = 0.5;
  opt.area_m2 = 0.25;
  const char *p = TU_WRITE(fx, "cm.csv", "extension [cm],load [kN]\n0,0\n25,1\n50,2\n75,3\n");
  deap_record *rec = tu_read_record(p, &opt);
  assert_true(rec->stretch[1] == 1.5 && rec->stretch[3] == 2.5);
  assert_true(rec->stress[1] == 4000.0 && rec->stress[3] == 12000.0);
  deap_record_free(rec);
  p = TU_WRITE(fx, "um.csv", "displacement (um);force (mN)\n0;0\n250000;500\n500000;1000\n750000;1500\n");
  rec = tu_read_record(p, &opt);
  assert_true(rec->stretch[1] == 1.5 && rec->stretch[3] == 2.5);
  assert_true(rec->stress[1] == 2.0 && rec->stress[3] == 6.0);
  deap_record_free(rec);
  p = TU_WRITE(fx, "m.csv", "displacement [m],force [N]\n0,0\n0.25,1\n0.5,2\n0.75,3\n");
  rec = tu_read_record(p, &opt);
  assert_true(rec->stretch[1] == 1.5 && rec->stress[1] == 4.0);
  deap_record_free(rec);
}

static void test_units_row_and_override(void **state) {
  tu_dir_fixture *fx = *state;
  deap_read_options opt = deap_read_default_options();
  opt.gauge_length_m = 0.080;
  opt.area_m2 = 1.0;
  /* unreadable names, units row only: roles from the units */
  const char *p = TU_WRITE(fx, "row.csv",
                        "x\xff\xfd,\xff,\xff\r\n(s),(mm),(N)\r\n0,0,0\r\n1,8,1\r\n2,16,2\r\n3,40,3\r\n");
  deap_record *rec = tu_read_record(p, &opt);
  assert_true(rec->stretch[1] == 1.1 && rec->stretch[3] == 1.5);
  assert_true(rec->time[3] == 3.0 && rec->stress[3] == 3.0);
  assert_non_null(strstr(rec->notes, "not readable"));
  assert_non_null(strstr(rec->notes, "units row used (line 2)"));
  assert_non_null(strstr(rec->notes, "column 2 taken as displacement from its unit 'mm'"));
  deap_record_free(rec);
  /* override: the file's own header is ignored, a leading index column skipped */
  p = TU_WRITE(fx, "ovr.csv",
            "n,a,b,c\n1,0,0,0\n2,500,8,1000\n3,1000,16,2000\n4,1500,40,3000\n");
  opt.columns = "skip, time [ms], displacement [mm], force [mN]";
  rec = tu_read_record(p, &opt);
  assert_int_equal(rec->n, 4);
  assert_true(rec->time[1] == 0.5 && rec->time[3] == 1.5);
  assert_true(rec->stretch[3] == 1.5);
  assert_true(rec->stress[1] == 1.0 && rec->stress[3] == 3.0);
  assert_int_equal(rec->line[0], 2);
  deap_record_free(rec);
  /* override without header: the first line is data */
  p = TU_WRITE(fx, "nohdr.csv", "0,1,0\n1,1.1,10\n2,1.2,20\n3,1.3,30\n");
  opt.columns = "time,stretch,stress[Pa]";
  rec = tu_read_record(p, &opt);
  assert_int_equal(rec->n, 4);
  assert_int_equal(rec->line[0], 1);
  assert_true(rec->stress[3] == 30.0);
  deap_record_free(rec);
}

static void test_line_endings(void **state) {
  tu_dir_fixture *fx = *state;
  /* old Mac CR-only, and a last line without a line break */
  const char *p = TU_WRITE(fx, "cr.csv", "stretch,stress [Pa]\r1,0\r1.5,1\r\r2,2\r2.5,3");
  deap_record *rec = tu_read_record(p, NULL);
  assert_int_equal(rec->n, 4);
  assert_int_equal(rec->line[3], 6);
  assert_true(rec->stretch[3] == 2.5 && rec->stress[3] == 3.0);
  deap_record_free(rec);
}

static void test_gbk_header(void **state) {
  tu_dir_fixture *fx = *state;
  deap_read_options opt = deap_read_default_options();
  opt.gauge_length_m = 0.080;
  opt.area_m2 = 22e-6;
  /* 时间,位移,力 in GBK, no units row: names alone are not enough (no units) */
  const char *p = TU_WRITE(fx, "gbk.csv",
                        "\xca\xb1\xbc\xe4(s),\xce\xbb\xd2\xc6(mm),\xc1\xa6(N)\r\n"
                        "\"0\",\"0\",\"-0.0011\"\r\n\"1\",\"8\",\"0.22\"\r\n\"2\",\"16\",\"0.44\"\r\n"
                        "\"3\",\"24\",\"0.66\"\r\n");
  deap_record *rec = tu_read_record(p, &opt);
  assert_non_null(strstr(rec->notes, "header in GBK"));
  assert_null(strstr(rec->notes, "units row"));
  assert_true(rec->stretch[1] == 1.1);
  assert_true(rec->stress[0] == -0.0011 / 22e-6);
  deap_record_free(rec);
}

static void test_relaxation_records(void **state) {
  tu_dir_fixture *fx = *state;
  deap_read_options opt = deap_read_default_options();
  opt.kind = DEAP_TEST_RELAXATION;
  /* ramp 0-1 s, hold 1-5 s */
  const char *p = TU_WRITE(fx, "relax.csv",
                        "time [s],stretch,stress [kPa]\n0,1,0\n0.5,1.25,30\n1,1.5,60\n2,1.5,50\n"
                        "3,1.5,45\n4,1.5,42\n5,1.5,41\n");
  deap_record *rec = tu_read_record(p, &opt);
  assert_true(rec->peak_stretch == 1.5);
  assert_int_equal(rec->peak_index, 2);
  deap_record_free(rec);
  /* without a stretch column: stretch NULL, peak_stretch NaN */
  p = TU_WRITE(fx, "step.csv", "time [s],stress [Pa]\n0,10\n1,8\n2,7\n3,6.5\n");
  rec = tu_read_record(p, &opt);
  assert_null(rec->stretch);
  assert_true(isnan(rec->peak_stretch));
  deap_record_free(rec);
  /* non-relaxing data only with allow_nonrelaxing */
  p = TU_WRITE(fx, "flat.csv",
            "time [s],stretch,stress [Pa]\n0,1,0\n1,1.5,5\n2,1.5,5\n3,1.5,5\n4,1.5,6\n");
  deap_record *bad = (deap_record *)1;
  deap_error err;
  assert_int_equal(deap_record_read(p, &opt, &bad, &err), DEAP_EDATA);
  assert_null(bad);
  assert_non_null(strstr(err.message, "does not decrease"));
  opt.allow_nonrelaxing = 1;
  rec = tu_read_record(p, &opt);
  assert_int_equal(rec->n, 5);
  deap_record_free(rec);
}

static void test_compression_flag(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "comp.csv",
                        "stretch,stress [Pa]\n0.9995,-1\n1,0\n0.9,-100\n0.8,-250\n");
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_read(p, NULL, &rec, &err), DEAP_EDATA);
  assert_int_equal(err.line, 4); /* 0.9995 is within the tolerance, 0.9 is not */
  deap_read_options opt = deap_read_default_options();
  opt.allow_compression = 1;
  rec = tu_read_record(p, &opt);
  assert_true(rec->stretch[3] == 0.8);
  deap_record_free(rec);
}

static void test_io_and_options(void **state) {
  tu_dir_fixture *fx = *state;
  deap_record *rec = (deap_record *)1;
  deap_error err;
  char missing[1100];
  snprintf(missing, sizeof missing, "%s/nope.csv", fx->dir);
  assert_int_equal(deap_record_read(missing, NULL, &rec, &err), DEAP_EIO);
  assert_null(rec);
  assert_non_null(strstr(err.message, "No such file"));
  assert_string_equal(err.file, missing);
  const char *p = TU_WRITE(fx, "ok.csv", "stretch,stress [Pa]\n1,0\n1.1,1\n1.2,2\n1.3,3\n");
  deap_read_options opt = deap_read_default_options();
  opt.gauge_length_m = -1;
  assert_int_equal(deap_record_read(p, &opt, &rec, &err), DEAP_EINVAL);
  opt = deap_read_default_options();
  opt.mode = (deap_mode)7;
  assert_int_equal(deap_record_read(p, &opt, &rec, &err), DEAP_EINVAL);
  opt = deap_read_default_options();
  opt.mode = DEAP_MODE_PURE_SHEAR;
  rec = tu_read_record(p, &opt);
  assert_int_equal(rec->mode, DEAP_MODE_PURE_SHEAR);
  assert_int_equal(rec->kind, DEAP_TEST_TENSILE);
  assert_string_equal(rec->path, p);
  deap_record_free(rec);
  deap_record_free(NULL);
}

static void test_sha256(void **state) {
  tu_dir_fixture *fx = *state;
  char hex[65];
  deap_error err;
  const char *p = TU_WRITE(fx, "abc.txt", "abc");
  assert_int_equal(deap_sha256_file(p, hex, &err), 0);
  /* FIPS 180-2 test vector */
  assert_string_equal(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  p = TU_WRITE(fx, "empty.txt", "");
  assert_int_equal(deap_sha256_file(p, hex, &err), 0);
  assert_string_equal(hex, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  char missing[1100];
  snprintf(missing, sizeof missing, "%s/nope", fx->dir);
  assert_int_equal(deap_sha256_file(missing, hex, &err), DEAP_EIO);
  /* the record's digest is of the file's bytes, as sha256sum computes it */
  p = TU_WRITE(fx, "rec.csv", "stretch,stress [Pa]\n1,0\n1.1,1\n1.2,2\n1.3,3\n");
  deap_record *rec = tu_read_record(p, NULL);
  char cmd[1200], out[256];
  snprintf(cmd, sizeof cmd, "sha256sum '%s'", p);
  if (tu_run(cmd, out, sizeof out) == 0) {
    out[64] = '\0';
    assert_string_equal(rec->sha256, out);
  }
  deap_record_free(rec);
}

static void test_from_arrays(void **state) {
  (void)state;
  const double t[5] = {0, 1, 2, 3, 4};
  const double s[5] = {1, 1.1, 1.3, 1.2, 1.05};
  const double P[5] = {0, 10, 30, 20, 5};
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_record_from_arrays("synthetic", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL,
                                           5, t, s, P, &rec, &err),
                   0);
  assert_int_equal(rec->n, 5);
  assert_true(rec->peak_stretch == 1.3);
  assert_int_equal(rec->peak_index, 2);
  assert_int_equal(rec->line[4], 5);
  assert_true(rec->time != t && rec->time[4] == 4.0);
  assert_string_equal(rec->path, "synthetic");
  deap_record_free(rec);
  /* without time */
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_TENSILE, DEAP_MODE_EQUIBIAXIAL, 5,
                                           NULL, s, P, &rec, &err),
                   0);
  assert_null(rec->time);
  deap_record_free(rec);
  /* too few rows */
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, 3, t, s,
                                           P, &rec, &err),
                   DEAP_EDATA);
  assert_null(rec);
  assert_non_null(strstr(err.message, "at least 4"));
  /* duplicate time in row 3 */
  const double tdup[5] = {0, 1, 1, 3, 4};
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, 5, tdup,
                                           s, P, &rec, &err),
                   DEAP_EDATA);
  assert_int_equal(err.line, 3);
  assert_non_null(strstr(err.message, "duplicate time stamp"));
  assert_non_null(strstr(err.message, "row 2"));
  /* NaN stress */
  const double Pnan[5] = {0, 10, NAN, 20, 5};
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, 5, t, s,
                                           Pnan, &rec, &err),
                   DEAP_EDATA);
  assert_int_equal(err.line, 3);
  /* tensile without stretch */
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_TENSILE, DEAP_MODE_UNIAXIAL, 5, t,
                                           NULL, P, &rec, &err),
                   DEAP_EINVAL);
  /* relaxation step without stretch */
  const double Pr[5] = {10, 8, 7, 6.5, 6.2};
  assert_int_equal(deap_record_from_arrays("x", DEAP_TEST_RELAXATION, DEAP_MODE_UNIAXIAL, 5, t,
                                           NULL, Pr, &rec, &err),
                   0);
  assert_null(rec->stretch);
  deap_record_free(rec);
}

/* Numbers are read in the C locale whatever the process locale says. */
static void test_locale_independent(void **state) {
  tu_dir_fixture *fx = *state;
  const char *names[] = {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8", "fr_FR.utf8"};
  const char *set = NULL;
  for (size_t i = 0; i < 4 && !set; ++i) set = setlocale(LC_NUMERIC, names[i]);
  if (!set) skip_msg("no locale with a decimal comma installed");
  /* the last row's 22 digits take the slow path (strtod_l), the others the fast one */
  const char *p = TU_WRITE(fx, "loc.csv", "stretch,stress [Pa]\n1,0\n1.5,0.25\n2,0.5\n2.5,1e-1\n"
                                          "3,0.1000000000000000000001\n");
  deap_record *rec = tu_read_record(p, NULL);
  setlocale(LC_NUMERIC, "C");
  assert_true(rec->stretch[1] == 1.5 && rec->stress[1] == 0.25 && rec->stress[3] == 0.1);
  assert_true(rec->stress[4] == 0.1000000000000000000001);
  deap_record_free(rec);
}

/* Many digits and exponents take the slow path (strtod) and must agree with it. */
static void test_number_paths(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "num.csv",
                        "stretch,stress [Pa]\n"
                        "1,0.1\n"
                        "1.000000000000000000001,123456789012345678901234\n"
                        "+1.25E+0,-7.5e-3\n"
                        "1.5,.5\n"
                        "2.,4.9406564584124654e-324\n");
  deap_record *rec = tu_read_record(p, NULL);
  assert_true(rec->stress[0] == strtod("0.1", NULL));
  assert_true(rec->stretch[1] == strtod("1.000000000000000000001", NULL));
  assert_true(rec->stress[1] == strtod("123456789012345678901234", NULL));
  assert_true(rec->stretch[2] == 1.25 && rec->stress[2] == strtod("-7.5e-3", NULL));
  assert_true(rec->stress[3] == 0.5);
  assert_true(rec->stretch[4] == 2.0 && rec->stress[4] == strtod("4.9406564584124654e-324", NULL));
  deap_record_free(rec);
}

/* Reading in several threads at once gives the same records (no shared mutable state). */
typedef struct job {
  const char *path;
  deap_read_options opt;
  int rc;
  size_t n;
  double last;
} job;

static void *read_job(void *arg) {
  job *j = arg;
  for (int k = 0; k < 5; ++k) {
    deap_record *rec = NULL;
    deap_error err;
    j->rc = deap_record_read(j->path, &j->opt, &rec, &err);
    if (j->rc) return NULL;
    j->n = rec->n;
    j->last = rec->stress[rec->n - 1];
    deap_record_free(rec);
  }
  return NULL;
}

static void test_threads(void **state) {
  (void)state;
  char buf[1024];
  const char *path = tu_shared_data("vhb4910-zhao/single-step-relaxation/3d0.csv", buf,
                                    sizeof buf);
  if (!path) skip_msg("../shared/data/vhb4910-zhao absent: thread test skipped");
  job jobs[4];
  pthread_t th[4];
  for (int i = 0; i < 4; ++i) {
    jobs[i] = (job){.path = path, .opt = deap_read_default_options()};
    jobs[i].opt.kind = DEAP_TEST_RELAXATION;
    jobs[i].opt.gauge_length_m = ZHAO_GAUGE_M;
    jobs[i].opt.area_m2 = ZHAO_AREA_M2;
    assert_int_equal(pthread_create(&th[i], NULL, read_job, &jobs[i]), 0);
  }
  for (int i = 0; i < 4; ++i) pthread_join(th[i], NULL);
  for (int i = 0; i < 4; ++i) {
    assert_int_equal(jobs[i].rc, 0);
    assert_int_equal(jobs[i].n, jobs[0].n);
    assert_true(jobs[i].last == jobs[0].last);
  }
}

/* Issue 13 #1: a true-stress column is converted (nominal = true / stretch) and the record
 * says so; the same numbers as nominal stress are left alone. */
static void test_true_stress_note(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "true.csv", "strain [%],True Stress (kPa)\n0,0\n50,3\n100,8\n200,15\n");
  deap_record *rec = tu_read_record(p, NULL);
  assert_int_equal(rec->n, 4);
  assert_true(rec->stress[1] == 2000.0 && rec->stress[2] == 4000.0 && rec->stress[3] == 5000.0);
  assert_non_null(strstr(rec->notes, "column 2 'True Stress (kPa)' is true stress: nominal "
                                     "stress = true stress / stretch (incompressible)"));
  deap_record_free(rec);
  p = TU_WRITE(fx, "nominal.csv", "strain [%],Nominal Stress (kPa)\n0,0\n50,3\n100,8\n200,15\n");
  rec = tu_read_record(p, NULL);
  assert_true(rec->stress[3] == 15000.0);
  assert_null(strstr(rec->notes, "true stress"));
  deap_record_free(rec);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_zhao_uniaxial),
      cmocka_unit_test(test_zhao_relaxation),
      cmocka_unit_test(test_zhao_mislabelled),
      cmocka_unit_test(test_zhao_needs_geometry),
      cmocka_unit_test_setup_teardown(test_semicolon_decimal_comma_bom, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_units_parentheses_tab, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_strain_fraction_and_nmm2, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_length_force_units_with_geometry, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_units_row_and_override, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_line_endings, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_gbk_header, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_relaxation_records, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_compression_flag, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_io_and_options, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_sha256, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test(test_from_arrays),
      cmocka_unit_test_setup_teardown(test_locale_independent, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_number_paths, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test(test_threads),
      cmocka_unit_test_setup_teardown(test_true_stress_note, tu_dir_setup, tu_dir_teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
