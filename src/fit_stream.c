/* deap_fit_stream: a purely hyperelastic fit of tensile files read in one streaming pass, each
 * row folded into the fit's QR factor as it arrives (fit_fold.h), so that memory does not grow
 * with the row count. The loading branch ends at the peak stretch, unknown until the file ends:
 * the rows after the current peak wait in a second fold, which joins the branch when a higher
 * peak follows and is dropped at the end. */
#define _POSIX_C_SOURCE 200809L /* strdup */
#include "fit_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* One file's read. */
typedef struct stream_state {
  deap__folded *fd;    /* the branch's rows and the shape */
  deap__fold pending;  /* rows after the current peak */
  int all;             /* DEAP_BRANCH_ALL: every row is in the branch */
} stream_state;

static int on_row(const deap_row *row, void *user) {
  stream_state *s = user;
  const int peak = deap__shape_row(&s->fd->shape, row->time, row->stretch);
  if (s->all || peak) {
    if (deap__fold_rows(&s->pending)) deap__fold_append(&s->fd->fold, &s->pending);
    deap__fold_push(&s->fd->fold, row->stretch, row->stress);
  } else {
    deap__fold_push(&s->pending, row->stretch, row->stress);
  }
  return 0;
}

/* Read paths[f] into folded[f] and its shell record (a deap_record without arrays). */
static int read_one(const char *path, const deap_read_options *ro, int all, deap__folded *fd,
                    stream_state *st, deap_record **shell, deap_stream_summary *sum,
                    deap_error *err) {
  if (ro->kind != DEAP_TEST_TENSILE)
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL,
                      "deap_fit_stream fits tensile tests only (a relaxation test needs the whole "
                      "record: deap_record_read and deap_fit)");
  deap__fold_init(&fd->fold, ro->mode);
  deap__shape_init(&fd->shape);
  deap__fold_init(&st->pending, ro->mode);
  st->fd = fd;
  st->all = all;
  int rc = deap_record_stream(path, ro, on_row, st, sum, err);
  if (rc) return rc;
  deap_record *r = calloc(1, sizeof *r);
  if (!r || !(r->path = strdup(path))) {
    free(r);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  memcpy(r->sha256, sum->sha256, sizeof r->sha256);
  memcpy(r->notes, sum->notes, sizeof r->notes);
  r->kind = DEAP_TEST_TENSILE;
  r->mode = ro->mode;
  r->n = sum->n;
  r->peak_stretch = sum->peak_stretch;
  r->peak_index = sum->peak_index;
  *shell = r;
  return DEAP_OK;
}

int deap_fit_stream(const char *const *paths, const deap_read_options *read_opts, size_t n_files,
                    const deap_fit_options *opt_in, deap_params *out,
                    deap_stream_summary *summaries, size_t *bad_file, deap_error *err) {
  if (err) deap_error_clear(err);
  if (bad_file) *bad_file = n_files;
  if (!paths || !read_opts || !out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_fit_stream: NULL argument");
  if (n_files == 0 || n_files > DEAP_MAX_INPUTS)
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_fit_stream: 1 to %d files (got %zu)", DEAP_MAX_INPUTS, n_files);
  const deap_fit_options opt = opt_in ? *opt_in : deap_fit_default_options();
  if (!(opt.prony_terms == 0 || opt.prony_terms == DEAP_PRONY_AUTO) ||
      !(opt.max_rows_per_file == 0 || opt.max_rows_per_file == DEAP_MAX_ROWS_AUTO))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "deap_fit_stream fits every row without Prony terms (prony_terms 0 or auto, "
                     "max_rows_per_file 0 or auto); downsampling and Prony terms need the records");
  deap__folded *folded = malloc(n_files * sizeof *folded);
  stream_state *st = malloc(sizeof *st);
  deap_record **shells = calloc(n_files, sizeof *shells);
  int rc = folded && st && shells ? DEAP_OK : DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  const int all = opt.branch == DEAP_BRANCH_ALL; /* auto is the loading branch without Prony terms */
  for (size_t f = 0; f < n_files && !rc; f++) {
    deap_stream_summary local;
    rc = read_one(paths[f], &read_opts[f], all, &folded[f], st, &shells[f],
                  summaries ? &summaries[f] : &local, err);
    if (rc && bad_file) *bad_file = f;
  }
  if (!rc) rc = deap__fit_folded((const deap_record *const *)shells, folded, n_files, &opt, out, err);
  for (size_t f = 0; shells && f < n_files; f++) deap_record_free(shells[f]);
  free(shells);
  free(st);
  free(folded);
  return rc;
}
