/* deapfit: the one way output files are written: to a temporary file beside the target, flushed,
 * fsync'ed and renamed over it (then the directory fsync'ed), so a reader never sees half a file
 * and a failure leaves nothing.
 *
 * Targets. A regular file is replaced only when overwrite is set. Special files (character or
 * block devices, FIFOs, sockets) and directories are refused, overwrite or not: the writer
 * neither replaces nor writes through them ("-" is standard output). A symbolic link counts as
 * existing, even when dangling; with overwrite the link itself is replaced by the new file and
 * what it pointed to is left alone. New files get mode 0666 less the process umask.
 *
 * Temporaries are named ".NAME.deapfit-tmp.PID" (then "-2", "-3", ... if taken) in the target's
 * directory: hidden, and recognisable (glob ".*.deapfit-tmp.*"). A process killed by SIGKILL or
 * a power cut can leave one; it is never read, and can be deleted when no deapfit runs. */
#ifndef DEAPFIT_IO_H
#define DEAPFIT_IO_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The tag every temporary's name carries, between ".NAME" and the process id. */
#define DEAP_ATOMIC_TEMP_TAG ".deapfit-tmp."

typedef struct deap_atomic_file deap_atomic_file;

/* Whether path can be written as above, before doing the work that produces it: DEAP_OK,
 * DEAP_EEXIST if it exists (a dangling symbolic link included) and !overwrite, DEAP_EIO for a
 * special file, a directory, or a missing or unwritable directory. deap_atomic_open checks the
 * same, and commit checks again (the target may appear meanwhile). */
DEAP_API int deap_output_check(const char *path, int overwrite, deap_error *err);

/* deap_output_check, and also DEAP_EEXIST when path is one of the n_inputs files inputs (the same
 * file: device and inode, through any link or other name), whatever overwrite says: an output
 * never replaces its own input. Entries of inputs that name no existing file are skipped (a
 * caller may pass every argument of a command line). */
DEAP_API int deap_output_check_inputs(const char *path, int overwrite, const char *const *inputs,
                                      size_t n_inputs, deap_error *err);

/* Whether path names a regular file (links followed), checked without opening it, so a FIFO
 * nobody writes to cannot block the reader: DEAP_OK, else DEAP_EIO saying what it is ("is a
 * FIFO (named pipe), not a regular WHAT") or why it cannot be checked. what: "parameter file". */
DEAP_API int deap_input_regular(const char *path, const char *what, deap_error *err);

/* Open path for atomic writing. Fails as deap_output_check does, or with DEAP_EIO if the
 * temporary cannot be created. path "-" writes to stdout (not atomic; nothing to rename). */
DEAP_API int deap_atomic_open(const char *path, int overwrite, deap_atomic_file **out,
                              deap_error *err);

/* The stream to write to; valid until commit or abort. */
DEAP_API FILE *deap_atomic_stream(deap_atomic_file *f);

/* Flush, sync and move into place, then free f. On any failure the temporary is removed, the
 * target is untouched, and DEAP_EIO (DEAP_EEXIST if a kept target appeared meanwhile) is
 * returned with the reason (e.g. "File too large", "No space left on device"). */
DEAP_API int deap_atomic_commit(deap_atomic_file *f, deap_error *err);

/* Discard the temporary and free f; NULL is a no-op. */
DEAP_API void deap_atomic_abort(deap_atomic_file *f);

/* Convenience: write a whole NUL-terminated string atomically. */
DEAP_API int deap_atomic_write_string(const char *path, int overwrite, const char *text,
                                      deap_error *err);

/* Unlink the temporary of every deap_atomic_file still open (up to 16 at a time), using only
 * async-signal-safe calls: for a signal handler, which then re-raises the signal. Streams stay
 * open and nothing is freed; the process is expected to end. */
DEAP_API void deap_atomic_cleanup_signal_safe(void);

#ifdef __cplusplus
}
#endif
#endif
