/* The one atomic writer (io.h): a temporary file beside the target, flushed, fsync'ed, renamed
 * (or hard-linked, when the target must not be replaced) into place, then the directory fsync'ed.
 * Open temporaries are listed in a fixed table that deap_atomic_cleanup_signal_safe() walks with
 * unlink() only, so a signal handler can remove them. */
#define _GNU_SOURCE /* fopencookie: a stream that keeps the errno of a failed write */
#include "deapfit/io.h"
#include "internal.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- the temporaries a signal handler may remove ---- */

#define N_SLOTS 16
#define SLOT_PATH 4096
enum { SLOT_FREE = 0, SLOT_CLAIMED, SLOT_ACTIVE };

static struct {
  atomic_int state;
  char path[SLOT_PATH];
} slots[N_SLOTS];

/* Slot index, or -1 when the table is full or the path too long (the file is then written as
 * usual but a signal leaves it behind, named as io.h says). */
static int slot_register(const char *path) {
  size_t len = strlen(path);
  if (len >= SLOT_PATH) return -1;
  for (int i = 0; i < N_SLOTS; i++) {
    int expect = SLOT_FREE;
    if (atomic_compare_exchange_strong(&slots[i].state, &expect, SLOT_CLAIMED)) {
      memcpy(slots[i].path, path, len + 1);
      atomic_store(&slots[i].state, SLOT_ACTIVE);
      return i;
    }
  }
  return -1;
}

static void slot_release(int i) {
  if (i >= 0) atomic_store(&slots[i].state, SLOT_FREE);
}

void deap_atomic_cleanup_signal_safe(void) {
  for (int i = 0; i < N_SLOTS; i++)
    if (atomic_load(&slots[i].state) == SLOT_ACTIVE) unlink(slots[i].path);
}

/* ---- checking a target ---- */

struct deap_atomic_file {
  FILE *stream;
  int fd;          /* of the temporary, until the stream is closed */
  int write_errno; /* why a write to the temporary failed (ENOSPC, EFBIG), else 0 */
  char *target;
  char *temp;
  char *dir; /* directory holding both, for the fsync after the rename */
  int slot;
  int is_stdout;
  int overwrite;
};

/* Directory part of path ("." when it has none); caller frees. */
static char *dir_of(const char *path) {
  const char *slash = strrchr(path, '/');
  if (!slash) return strdup(".");
  size_t len = slash == path ? 1 : (size_t)(slash - path);
  char *d = malloc(len + 1);
  if (d) {
    memcpy(d, path, len);
    d[len] = '\0';
  }
  return d;
}

static const char *kind_of(mode_t m) {
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISFIFO(m)) return "a FIFO (named pipe)";
  if (S_ISSOCK(m)) return "a socket";
  if (S_ISDIR(m)) return "a directory";
  return "not a regular file";
}

static int check_dir(const char *path, deap_error *err) {
  const char *slash = strrchr(path, '/');
  if (slash && !slash[1])
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "names a directory, not an output file");
  char *dir = dir_of(path);
  if (!dir) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  struct stat st;
  int rc = DEAP_OK;
  if (stat(dir, &st) != 0)
    rc = deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot write here: the directory '%s': %s", dir,
                   strerror(errno));
  else if (!S_ISDIR(st.st_mode))
    rc = deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot write here: '%s' is not a directory", dir);
  else if (access(dir, W_OK | X_OK) != 0)
    rc = deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot write to the directory '%s': %s", dir,
                   strerror(errno));
  free(dir);
  return rc;
}

int deap_output_check_inputs(const char *path, int overwrite, const char *const *inputs,
                             size_t n_inputs, deap_error *err) {
  struct stat out;
  if (path && strcmp(path, "-") != 0 && stat(path, &out) == 0)
    for (size_t i = 0; i < n_inputs; i++) {
      struct stat in;
      if (!inputs[i] || stat(inputs[i], &in) != 0 || !S_ISREG(in.st_mode)) continue;
      if (in.st_dev == out.st_dev && in.st_ino == out.st_ino)
        return deap__fail(err, DEAP_EEXIST, path, 0, 0, NULL,
                          "is also an input of this command (%s%s%s): an output never replaces "
                          "its own input, even with option overwrite; choose another output",
                          strcmp(inputs[i], path) ? "as '" : "the same file",
                          strcmp(inputs[i], path) ? inputs[i] : "",
                          strcmp(inputs[i], path) ? "'" : "");
    }
  return deap_output_check(path, overwrite, err);
}

int deap_input_regular(const char *path, const char *what, deap_error *err) {
  struct stat st;
  if (!path || !path[0]) return DEAP_FAIL(err, DEAP_EINVAL, "no %s given", what);
  if (stat(path, &st) != 0)
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot open %s: %s", what, strerror(errno));
  if (!S_ISREG(st.st_mode))
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "is %s, not a regular %s: not read%s",
                      kind_of(st.st_mode), what, S_ISDIR(st.st_mode) ? "" :
                      " (reading a FIFO or device could block or never end)");
  return DEAP_OK;
}

int deap_output_check(const char *path, int overwrite, deap_error *err) {
  if (!path || !path[0]) return DEAP_FAIL(err, DEAP_EINVAL, "no output path given");
  if (strcmp(path, "-") == 0) return DEAP_OK;
  struct stat st;
  if (lstat(path, &st) != 0) {
    if (errno != ENOENT && errno != ENOTDIR)
      return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot check the output path: %s", strerror(errno));
    return check_dir(path, err);
  }
  if (S_ISLNK(st.st_mode)) {
    struct stat to;
    if (stat(path, &to) != 0) {
      char link[256];
      ssize_t n = readlink(path, link, sizeof link - 1);
      link[n > 0 ? n : 0] = '\0';
      if (!overwrite)
        return deap__fail(err, DEAP_EEXIST, path, 0, 0, NULL,
                         "is a symbolic link to '%s', which does not exist; not followed or "
                         "overwritten (option overwrite replaces the link itself)", link);
      return check_dir(path, err);
    }
    st = to;
  }
  if (!S_ISREG(st.st_mode))
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL,
                     "is %s: deapfit writes regular files only, and never replaces or writes "
                     "through a special file (use -o - for standard output)", kind_of(st.st_mode));
  if (!overwrite)
    return deap__fail(err, DEAP_EEXIST, path, 0, 0, NULL,
                     "output file exists; not overwritten (option overwrite replaces it)");
  return check_dir(path, err);
}

/* ---- writing ---- */

static void atomic_free(deap_atomic_file *f) {
  slot_release(f->slot);
  free(f->target);
  free(f->temp);
  free(f->dir);
  free(f);
}

/* Create the temporary ".NAME.deapfit-tmp.PID" (then "-2", "-3", ... if taken) beside path with
 * mode 0666 less the umask; returns its descriptor or -1 with errno set. */
static int create_temp(deap_atomic_file *f, const char *path) {
  const char *slash = strrchr(path, '/');
  const char *base = slash ? slash + 1 : path;
  int prefix = (int)(base - path);
  int base_len = (int)strlen(base);
  if (base_len > 200) base_len = 200; /* room for the tag within NAME_MAX */
  size_t cap = strlen(path) + 64;
  f->temp = malloc(cap);
  if (!f->temp) {
    errno = ENOMEM;
    return -1;
  }
  for (int n = 1; n <= 100; n++) {
    char suffix[16] = "";
    if (n > 1) snprintf(suffix, sizeof suffix, "-%d", n);
    snprintf(f->temp, cap, "%.*s.%.*s" DEAP_ATOMIC_TEMP_TAG "%ld%s", prefix, path, base_len, base,
             (long)getpid(), suffix);
    int fd = open(f->temp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0 || errno != EEXIST) return fd;
  }
  return -1;
}

#ifdef __GLIBC__
static ssize_t cookie_write(void *cookie, const char *buf, size_t n) {
  deap_atomic_file *f = cookie;
  size_t done = 0;
  while (done < n) {
    ssize_t w = write(f->fd, buf + done, n - done);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      f->write_errno = w < 0 ? errno : EIO;
      return (ssize_t)done; /* short: the stream sets its error flag */
    }
    done += (size_t)w;
  }
  return (ssize_t)n;
}

static int cookie_close(void *cookie) {
  deap_atomic_file *f = cookie;
  int rc = close(f->fd);
  f->fd = -1;
  return rc;
}

static FILE *open_stream(deap_atomic_file *f) {
  cookie_io_functions_t io = {.read = NULL, .write = cookie_write, .seek = NULL, .close = cookie_close};
  FILE *s = fopencookie(f, "w", io);
  if (s) setvbuf(s, NULL, _IOFBF, 1 << 16);
  return s;
}
#else
static FILE *open_stream(deap_atomic_file *f) { return fdopen(f->fd, "w"); }
#endif

int deap_atomic_open(const char *path, int overwrite, deap_atomic_file **out, deap_error *err) {
  *out = NULL;
  int rc = deap_output_check(path, overwrite, err);
  if (rc) return rc;
  deap_atomic_file *f = calloc(1, sizeof *f);
  if (!f) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  f->slot = -1;
  if (strcmp(path, "-") == 0) {
    f->stream = stdout;
    f->is_stdout = 1;
    *out = f;
    return DEAP_OK;
  }
  f->target = strdup(path);
  f->dir = dir_of(path);
  if (!f->target || !f->dir) {
    atomic_free(f);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  int fd = create_temp(f, path);
  if (fd < 0) {
    int e = errno;
    free(f->temp);
    f->temp = NULL;
    atomic_free(f);
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot create a temporary file beside it: %s",
                     strerror(e));
  }
  f->slot = slot_register(f->temp);
  f->fd = fd;
  f->stream = open_stream(f);
  if (!f->stream) {
    close(fd);
    deap_atomic_abort(f);
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot open temporary file");
  }
  f->overwrite = overwrite;
  *out = f;
  return DEAP_OK;
}

FILE *deap_atomic_stream(deap_atomic_file *f) { return f ? f->stream : NULL; }

/* Flush, fsync and close the temporary; 0 or the errno of the first failure. */
static int finish_temp(deap_atomic_file *f) {
  int e = 0;
  if (ferror(f->stream)) e = f->write_errno ? f->write_errno : EIO;
  if (!e && fflush(f->stream) != 0) e = f->write_errno ? f->write_errno : errno;
  if (!e && fsync(f->fd) != 0) e = errno;
  if (fclose(f->stream) != 0 && !e) e = f->write_errno ? f->write_errno : errno;
  f->stream = NULL;
  return e;
}

/* Make the rename durable; filesystems that cannot sync a directory (EINVAL) are not a failure. */
static int sync_dir(const char *dir) {
  int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  int e = fsync(fd) != 0 && errno != EINVAL && errno != ENOTSUP ? errno : 0;
  close(fd);
  return e;
}

/* Move the finished temporary to the target; a deap status. */
static int place(deap_atomic_file *f, deap_error *err) {
  struct stat st;
  /* a special file that appeared since deap_atomic_open is not replaced either */
  if (f->overwrite && stat(f->target, &st) == 0 && !S_ISREG(st.st_mode))
    return deap__fail(err, DEAP_EIO, f->target, 0, 0, NULL,
                     "became %s while writing; not replaced, nothing was written", kind_of(st.st_mode));
  if (f->overwrite) {
    if (rename(f->temp, f->target) != 0)
      return deap__fail(err, DEAP_EIO, f->target, 0, 0, NULL,
                       "cannot move the finished file into place: %s; nothing was written", strerror(errno));
    return DEAP_OK;
  }
  /* link() fails if the target appeared meanwhile: never clobber a file we were told to keep */
  if (link(f->temp, f->target) != 0) {
    int e = errno;
    if (e == EEXIST)
      return deap__fail(err, DEAP_EEXIST, f->target, 0, 0, NULL,
                       "output file appeared while writing; not overwritten");
    return deap__fail(err, DEAP_EIO, f->target, 0, 0, NULL,
                     "cannot move the finished file into place: %s; nothing was written", strerror(e));
  }
  unlink(f->temp);
  return DEAP_OK;
}

int deap_atomic_commit(deap_atomic_file *f, deap_error *err) {
  if (!f) return DEAP_FAIL(err, DEAP_EINVAL, "no file");
  if (f->is_stdout) {
    int bad = fflush(stdout) != 0 || ferror(stdout);
    atomic_free(f);
    return bad ? DEAP_FAIL(err, DEAP_EIO, "error writing to standard output") : DEAP_OK;
  }
  int e = finish_temp(f);
  int rc = e ? deap__fail(err, DEAP_EIO, f->target, 0, 0, NULL, "write failed (%s); nothing was written",
                         strerror(e))
             : place(f, err);
  if (rc) {
    unlink(f->temp);
  } else if ((e = sync_dir(f->dir)) != 0) {
    rc = deap__fail(err, DEAP_EIO, f->target, 0, 0, NULL,
                   "written, but syncing its directory failed (%s): the file may not survive a crash",
                   strerror(e));
  }
  atomic_free(f);
  return rc;
}

void deap_atomic_abort(deap_atomic_file *f) {
  if (!f) return;
  if (!f->is_stdout) {
    if (f->stream) fclose(f->stream);
    if (f->temp) unlink(f->temp);
  }
  atomic_free(f);
}

int deap_atomic_write_string(const char *path, int overwrite, const char *text, deap_error *err) {
  deap_atomic_file *f;
  int rc = deap_atomic_open(path, overwrite, &f, err);
  if (rc) return rc;
  if (fputs(text, deap_atomic_stream(f)) == EOF && f->is_stdout) {
    deap_atomic_abort(f);
    return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "write failed");
  }
  return deap_atomic_commit(f, err); /* a failed fputs sets the error flag commit reports */
}
