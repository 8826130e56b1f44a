/* The reader's streaming: a file read through its 2 MiB buffer (rows across buffer ends), the
 * caps on rows and line length, and deap_record_stream against deap_record_read. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/record.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* deap_record_read reads through a buffer of 2 * 1 MiB + 2 bytes (record_internal.h
 * DEAP_MAX_LINE_BYTES); the first read ends there. */
#define READ_BUFFER ((size_t)2 * (1 << 20) + 2)

/* A 3 MB CRLF file whose first buffer ends between a '\r' and its '\n', with rows across
 * later buffer ends too: every row, value and line number as written, and the digest of the
 * whole file. */
static void test_streaming_boundaries(void **state) {
  tu_dir_fixture *fx = *state;
  const size_t rows = 150000;
  size_t cap = 64 * rows + 256, len = 0;
  char *buf = malloc(cap);
  assert_non_null(buf);
  len += (size_t)sprintf(buf, "time [s],stretch,stress [Pa]\r\n");
  size_t pad_row = 0, pad = 0;
  for (size_t i = 0; i < rows; ++i) {
    char row[64];
    int n = sprintf(row, "%zu,%.6f,%zu\r\n", i, 1.0 + 1e-6 * (double)i, i);
    size_t cr = len + (size_t)n - 2;
    if (!pad_row && cr + 3 <= READ_BUFFER - 1 && cr + 3 + (size_t)n + 2 > READ_BUFFER - 1) {
      /* a comment line (>= 3 bytes) before this row moves its '\r' to the buffer's last byte
       * (the next row would be past it: row lengths grow by at most one byte) */
      pad_row = i;
      pad = READ_BUFFER - 1 - cr;
      buf[len++] = '#';
      for (size_t k = 0; k + 3 < pad; ++k) buf[len++] = 'x';
      buf[len++] = '\r';
      buf[len++] = '\n';
    }
    memcpy(buf + len, row, (size_t)n);
    len += (size_t)n;
  }
  assert_true(pad_row > 0 && len > READ_BUFFER + 1);
  assert_true(buf[READ_BUFFER - 1] == '\r' && buf[READ_BUFFER] == '\n');
  const char *p = tu_write_file(fx, "big_crlf.csv", buf, len);
  free(buf);
  deap_record *rec = tu_read_record(p, NULL);
  assert_int_equal(rec->n, rows);
  for (size_t i = 0; i < rows; ++i) {
    char txt[32];
    snprintf(txt, sizeof txt, "%.6f", 1.0 + 1e-6 * (double)i);
    if (rec->time[i] != (double)i || rec->stress[i] != (double)i ||
        rec->stretch[i] != strtod(txt, NULL) ||
        rec->line[i] != (long)(i + 2 + (i >= pad_row)))
      fail_msg("row %zu: %g %g %g line %ld", i, rec->time[i], rec->stretch[i], rec->stress[i],
               rec->line[i]);
  }
  assert_string_equal(rec->notes, "1 comment line skipped");
  char hex[65];
  deap_error err;
  assert_int_equal(deap_sha256_file(p, hex, &err), 0);
  assert_string_equal(rec->sha256, hex);
  deap_record_free(rec);
}

/* max_rows: a file with exactly that many rows reads; one more row is refused on its line. */
static void test_row_cap(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "cap.csv", "stretch,stress [Pa]\n1,0\n1.1,1\n1.2,2\n1.3,3\n1.4,4\n");
  deap_read_options opt = deap_read_default_options();
  assert_int_equal(opt.max_rows, DEAP_READ_MAX_ROWS);
  opt.max_rows = 5;
  deap_record *rec = tu_read_record(p, &opt);
  assert_int_equal(rec->n, 5);
  deap_record_free(rec);
  opt.max_rows = 4;
  deap_error err;
  assert_int_equal(deap_record_read(p, &opt, &rec, &err), DEAP_EDATA);
  assert_null(rec);
  assert_int_equal(err.line, 6);
  assert_non_null(strstr(err.message, "more than 4 data rows"));
  assert_non_null(strstr(err.message, "max_rows"));
}

/* Endless or binary input is refused at once: /dev/zero (a NUL byte on line 1) and a line
 * without a break longer than the 1 MiB line cap. */
static void test_endless_input(void **state) {
  tu_dir_fixture *fx = *state;
  deap_record *rec = NULL;
  deap_error err;
  FILE *z = fopen("/dev/zero", "rb");
  if (z) {
    fclose(z);
    assert_int_equal(deap_record_read("/dev/zero", NULL, &rec, &err), DEAP_EPARSE);
    assert_non_null(strstr(err.message, "NUL byte"));
  }
  size_t len = 3 << 20;
  char *buf = malloc(len);
  assert_non_null(buf);
  memset(buf, '1', len);
  const char *p = tu_write_file(fx, "long_line.csv", buf, len);
  free(buf);
  assert_int_equal(deap_record_read(p, NULL, &rec, &err), DEAP_EPARSE);
  assert_null(rec);
  assert_int_equal(err.line, 1);
  assert_non_null(strstr(err.message, "line longer than 1048576 bytes"));
}

/* deap_record_stream delivers the rows deap_record_read keeps, with the same checks and
 * messages, and stops when the callback asks. */
typedef struct stream_sink {
  const deap_record *ref;
  size_t seen, stop_at;
  int mismatch;
} stream_sink;

static int sink_row(const deap_row *row, void *user) {
  stream_sink *k = user;
  const deap_record *ref = k->ref;
  size_t i = row->index;
  if (!ref) {
    k->seen++;
    return 0;
  }
  if (i != k->seen || i >= ref->n || row->line != ref->line[i] || row->time != ref->time[i] ||
      row->stretch != ref->stretch[i] || row->stress != ref->stress[i])
    k->mismatch = 1;
  k->seen++;
  return k->stop_at && k->seen == k->stop_at;
}

static void test_stream_rows(void **state) {
  tu_dir_fixture *fx = *state;
  const char *p = TU_WRITE(fx, "s.csv", "# test\ntime [s],strain [%],stress [kPa]\n0,0,0\n1,10,1.5\n"
                                     "2,20,3\n3,35,4.5\n4,30,4\n");
  deap_record *rec = tu_read_record(p, NULL);
  stream_sink k = {.ref = rec};
  deap_stream_summary sum;
  deap_error err;
  assert_int_equal(deap_record_stream(p, NULL, sink_row, &k, &sum, &err), 0);
  assert_false(k.mismatch);
  assert_int_equal(k.seen, 5);
  assert_int_equal(sum.n, rec->n);
  assert_string_equal(sum.sha256, rec->sha256);
  assert_true(sum.peak_stretch == rec->peak_stretch);
  assert_int_equal(sum.peak_index, rec->peak_index);
  assert_int_equal(sum.peak_line, rec->line[rec->peak_index]);
  assert_string_equal(sum.notes, rec->notes);
  k = (stream_sink){.ref = rec, .stop_at = 2};
  assert_int_equal(deap_record_stream(p, NULL, sink_row, &k, NULL, &err), DEAP_ECANCELED);
  assert_int_equal(k.seen, 2);
  deap_record_free(rec);
  /* a bad row: the same status, line and message as deap_record_read */
  p = TU_WRITE(fx, "bad.csv", "time [s],stretch,stress [Pa]\n0,1,0\n1,1.1,1\n0.5,1.2,2\n3,1.3,3\n");
  deap_error e1, e2;
  assert_int_equal(deap_record_read(p, NULL, &rec, &e1), DEAP_EDATA);
  k = (stream_sink){.ref = NULL};
  assert_int_equal(deap_record_stream(p, NULL, sink_row, &k, NULL, &e2), DEAP_EDATA);
  assert_int_equal(e1.line, e2.line);
  assert_int_equal(e1.column, e2.column);
  assert_string_equal(e1.message, e2.message);
  deap_read_options opt = deap_read_default_options();
  opt.kind = DEAP_TEST_RELAXATION;
  assert_int_equal(deap_record_stream(p, &opt, sink_row, &k, NULL, &e2), DEAP_EINVAL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_streaming_boundaries, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_row_cap, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_endless_input, tu_dir_setup, tu_dir_teardown),
      cmocka_unit_test_setup_teardown(test_stream_rows, tu_dir_setup, tu_dir_teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
