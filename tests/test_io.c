/* The atomic writer (io.h) on the targets that broke it: special files (a FIFO made here, and a
 * symbolic link to a character device, which is only stat'ed), dangling symbolic links,
 * directories, the umask, the temporary's name and its removal by the signal-safe cleanup, a
 * file-size limit (EFBIG), and targets that appear or change type while the file is written. */
#define _DEFAULT_SOURCE
#include "testutil.h"
#include "deapfit/io.h"

#include <errno.h>
#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

typedef struct io_env {
  char *dir;
} io_env;

static int setup(void **state) {
  io_env *e = calloc(1, sizeof *e);
  if (!e || !(e->dir = tu_tempdir())) return -1;
  *state = e;
  return 0;
}

static int teardown(void **state) {
  io_env *e = *state;
  tu_rmtree(e->dir);
  free(e->dir);
  free(e);
  return 0;
}

static void path_in(const io_env *e, const char *name, char *out, size_t n) {
  snprintf(out, n, "%s/%s", e->dir, name);
}

static void slurp(const char *path, char *buf, size_t n) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  size_t got = fread(buf, 1, n - 1, f);
  buf[got] = '\0';
  fclose(f);
}

/* Names in the directory holding the deapfit temporary tag; the first one goes to first. */
static int count_temps(const io_env *e, char *first, size_t n) {
  DIR *d = opendir(e->dir);
  assert_non_null(d);
  int count = 0;
  struct dirent *de;
  while ((de = readdir(d)) != NULL) {
    if (!strstr(de->d_name, DEAP_ATOMIC_TEMP_TAG)) continue;
    if (count++ == 0 && first) snprintf(first, n, "%s", de->d_name);
  }
  closedir(d);
  return count;
}

#define EXPECT_MSG(err, needle)                                                                 \
  do {                                                                                         \
    if (!strstr((err).message, (needle)))                                                      \
      fail_msg("message '%s' lacks '%s'", (err).message, (needle));                            \
  } while (0)

static void test_new_file_honours_umask(void **state) {
  io_env *e = *state;
  static const mode_t masks[] = {022, 027, 077};
  for (size_t i = 0; i < 3; i++) {
    char p[1024], name[32];
    snprintf(name, sizeof name, "m%zu.txt", i);
    path_in(e, name, p, sizeof p);
    mode_t old = umask(masks[i]);
    deap_error err;
    int rc = deap_atomic_write_string(p, 0, "hello\n", &err);
    umask(old);
    assert_int_equal(rc, DEAP_OK);
    struct stat st;
    assert_int_equal(stat(p, &st), 0);
    if ((st.st_mode & 0777) != (0666 & ~masks[i]))
      fail_msg("umask %03o: mode %03o, expected %03o", (unsigned)masks[i], (unsigned)(st.st_mode & 0777),
               (unsigned)(0666 & ~masks[i]));
  }
}

static void test_existing_file_kept_or_replaced(void **state) {
  io_env *e = *state;
  char p[1024], buf[64];
  path_in(e, "x.json", p, sizeof p);
  deap_error err;
  assert_int_equal(deap_atomic_write_string(p, 0, "old\n", &err), DEAP_OK);
  assert_int_equal(deap_output_check(p, 0, &err), DEAP_EEXIST);
  assert_int_equal(deap_atomic_write_string(p, 0, "new\n", &err), DEAP_EEXIST);
  EXPECT_MSG(err, "exists; not overwritten");
  slurp(p, buf, sizeof buf);
  assert_string_equal(buf, "old\n");
  assert_int_equal(deap_output_check(p, 1, &err), DEAP_OK);
  assert_int_equal(deap_atomic_write_string(p, 1, "new\n", &err), DEAP_OK);
  slurp(p, buf, sizeof buf);
  assert_string_equal(buf, "new\n");
  assert_int_equal(count_temps(e, NULL, 0), 0);
}

/* A FIFO is refused with and without overwrite, and stays a FIFO (nothing opened it). */
static void test_fifo_is_never_replaced(void **state) {
  io_env *e = *state;
  char p[1024];
  path_in(e, "pipe", p, sizeof p);
  assert_int_equal(mkfifo(p, 0600), 0);
  for (int overwrite = 0; overwrite < 2; overwrite++) {
    deap_error err;
    assert_int_equal(deap_atomic_write_string(p, overwrite, "x\n", &err), DEAP_EIO);
    EXPECT_MSG(err, "is a FIFO");
    EXPECT_MSG(err, "regular files only");
    struct stat st;
    assert_int_equal(lstat(p, &st), 0);
    assert_true(S_ISFIFO(st.st_mode));
  }
  assert_int_equal(count_temps(e, NULL, 0), 0);
}

/* A symbolic link to a character device (the system's /dev/null, only stat'ed here): refused,
 * and the link itself is left in place too. */
static void test_link_to_device_is_refused(void **state) {
  io_env *e = *state;
  char p[1024];
  path_in(e, "devlink", p, sizeof p);
  assert_int_equal(symlink("/dev/null", p), 0);
  deap_error err;
  assert_int_equal(deap_atomic_write_string(p, 1, "x\n", &err), DEAP_EIO);
  EXPECT_MSG(err, "character device");
  struct stat st;
  assert_int_equal(lstat(p, &st), 0);
  assert_true(S_ISLNK(st.st_mode));
}

static void test_dangling_link(void **state) {
  io_env *e = *state;
  char p[1024], gone[1024], buf[64];
  path_in(e, "link.json", p, sizeof p);
  path_in(e, "gone.json", gone, sizeof gone);
  assert_int_equal(symlink("gone.json", p), 0);
  deap_error err;
  assert_int_equal(deap_output_check(p, 0, &err), DEAP_EEXIST);
  assert_int_equal(deap_atomic_write_string(p, 0, "x\n", &err), DEAP_EEXIST);
  EXPECT_MSG(err, "symbolic link to 'gone.json', which does not exist");
  if (strstr(err.message, "appeared")) fail_msg("wrong message: %s", err.message);
  /* with overwrite the link itself is replaced; its target is not created */
  assert_int_equal(deap_atomic_write_string(p, 1, "x\n", &err), DEAP_OK);
  struct stat st;
  assert_int_equal(lstat(p, &st), 0);
  assert_true(S_ISREG(st.st_mode));
  slurp(p, buf, sizeof buf);
  assert_string_equal(buf, "x\n");
  assert_int_not_equal(lstat(gone, &st), 0);
}

static void test_directories(void **state) {
  io_env *e = *state;
  char p[1024];
  deap_error err;
  assert_int_equal(deap_atomic_write_string(e->dir, 1, "x\n", &err), DEAP_EIO);
  EXPECT_MSG(err, "is a directory");
  path_in(e, "no/such/dir/x.json", p, sizeof p);
  assert_int_equal(deap_output_check(p, 0, &err), DEAP_EIO);
  EXPECT_MSG(err, "No such file or directory");
  assert_int_equal(deap_output_check("-", 0, &err), DEAP_OK);
}

/* The temporary is ".NAME.deapfit-tmp.PID" beside the target, "-2" for a second writer; the
 * signal-safe cleanup unlinks every open one, after which commit fails and leaves nothing. */
static void test_temporary_name_and_cleanup(void **state) {
  io_env *e = *state;
  char p[1024], name[256], want[256];
  path_in(e, "out.csv", p, sizeof p);
  deap_atomic_file *a, *b;
  deap_error err;
  assert_int_equal(deap_atomic_open(p, 0, &a, &err), DEAP_OK);
  fputs("partial", deap_atomic_stream(a));
  assert_int_equal(count_temps(e, name, sizeof name), 1);
  snprintf(want, sizeof want, ".out.csv" DEAP_ATOMIC_TEMP_TAG "%ld", (long)getpid());
  assert_string_equal(name, want);
  assert_int_equal(deap_atomic_open(p, 0, &b, &err), DEAP_OK);
  assert_int_equal(count_temps(e, NULL, 0), 2);
  char second[1024];
  snprintf(second, sizeof second, "%s/%s-2", e->dir, want);
  struct stat st;
  assert_int_equal(stat(second, &st), 0);
  deap_atomic_cleanup_signal_safe();
  assert_int_equal(count_temps(e, NULL, 0), 0);
  assert_int_equal(deap_atomic_commit(a, &err), DEAP_EIO);
  deap_atomic_abort(b);
  assert_int_not_equal(stat(p, &st), 0);
  /* after commit or abort the cleanup has nothing left to remove */
  assert_int_equal(deap_atomic_write_string(p, 0, "done\n", &err), DEAP_OK);
  deap_atomic_cleanup_signal_safe();
  assert_int_equal(stat(p, &st), 0);
}

/* Past RLIMIT_FSIZE, with SIGXFSZ ignored as the CLI does: a clear failure, nothing left. */
static void test_file_size_limit(void **state) {
  io_env *e = *state;
  char p[1024];
  path_in(e, "big.csv", p, sizeof p);
  size_t n = 1 << 20;
  char *text = malloc(n + 1);
  assert_non_null(text);
  memset(text, 'x', n);
  text[n] = '\0';
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    struct rlimit rl = {65536, 65536};
    signal(SIGXFSZ, SIG_IGN);
    if (setrlimit(RLIMIT_FSIZE, &rl) != 0) _exit(90);
    deap_error err;
    int rc = deap_atomic_write_string(p, 0, text, &err);
    if (!(rc == DEAP_EIO && strstr(err.message, "File too large"))) fprintf(stderr, "rc %d: %s\n", rc, err.message);
    _exit(rc == DEAP_EIO && strstr(err.message, "File too large") ? 0 : 91);
  }
  int status;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  free(text);
  assert_true(WIFEXITED(status));
  if (WEXITSTATUS(status) != 0) fail_msg("child exit %d (91: no 'File too large' failure)", WEXITSTATUS(status));
  struct stat st;
  assert_int_not_equal(stat(p, &st), 0);
  assert_int_equal(count_temps(e, NULL, 0), 0);
}

/* The target changes while the file is written: a kept file that appears is not clobbered,
 * and a FIFO that appears is not replaced even with overwrite. */
static void test_target_changes_while_writing(void **state) {
  io_env *e = *state;
  char p[1024], buf[64];
  path_in(e, "race.json", p, sizeof p);
  deap_atomic_file *f;
  deap_error err;
  assert_int_equal(deap_atomic_open(p, 0, &f, &err), DEAP_OK);
  fputs("mine\n", deap_atomic_stream(f));
  FILE *other = fopen(p, "w");
  fputs("theirs\n", other);
  fclose(other);
  assert_int_equal(deap_atomic_commit(f, &err), DEAP_EEXIST);
  EXPECT_MSG(err, "appeared while writing");
  slurp(p, buf, sizeof buf);
  assert_string_equal(buf, "theirs\n");
  assert_int_equal(unlink(p), 0);

  assert_int_equal(deap_atomic_open(p, 1, &f, &err), DEAP_OK);
  fputs("mine\n", deap_atomic_stream(f));
  assert_int_equal(mkfifo(p, 0600), 0);
  assert_int_equal(deap_atomic_commit(f, &err), DEAP_EIO);
  EXPECT_MSG(err, "became a FIFO");
  struct stat st;
  assert_int_equal(lstat(p, &st), 0);
  assert_true(S_ISFIFO(st.st_mode));
  assert_int_equal(count_temps(e, NULL, 0), 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_new_file_honours_umask, setup, teardown),
      cmocka_unit_test_setup_teardown(test_existing_file_kept_or_replaced, setup, teardown),
      cmocka_unit_test_setup_teardown(test_fifo_is_never_replaced, setup, teardown),
      cmocka_unit_test_setup_teardown(test_link_to_device_is_refused, setup, teardown),
      cmocka_unit_test_setup_teardown(test_dangling_link, setup, teardown),
      cmocka_unit_test_setup_teardown(test_directories, setup, teardown),
      cmocka_unit_test_setup_teardown(test_temporary_name_and_cleanup, setup, teardown),
      cmocka_unit_test_setup_teardown(test_file_size_limit, setup, teardown),
      cmocka_unit_test_setup_teardown(test_target_changes_while_writing, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
