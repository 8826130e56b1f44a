/* deapfit: the one way output files are written: to a temporary file beside the target, flushed,
 * fsync'ed and renamed over it, so a reader never sees half a file and a failure leaves nothing. */
#ifndef DEAPFIT_IO_H
#define DEAPFIT_IO_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct deap_atomic_file deap_atomic_file;

/* Open path for atomic writing. Fails with DEAP_EEXIST if path exists and !overwrite, DEAP_EIO if
 * the temporary cannot be created. path "-" writes to stdout (not atomic; nothing to rename). */
DEAP_API int deap_atomic_open(const char *path, int overwrite, deap_atomic_file **out,
                              deap_error *err);

/* The stream to write to; valid until commit or abort. */
DEAP_API FILE *deap_atomic_stream(deap_atomic_file *f);

/* Flush, sync and rename into place, then free f. On any failure the temporary is removed, the
 * target is untouched, and DEAP_EIO is returned. */
DEAP_API int deap_atomic_commit(deap_atomic_file *f, deap_error *err);

/* Discard the temporary and free f; NULL is a no-op. */
DEAP_API void deap_atomic_abort(deap_atomic_file *f);

/* Convenience: write a whole NUL-terminated string atomically. */
DEAP_API int deap_atomic_write_string(const char *path, int overwrite, const char *text,
                                      deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
