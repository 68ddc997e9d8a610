/* The interpreter named on the first line of the stack's console scripts in the venv
 * (scripts/setup.sh compiles it to .venv/bin/jlo-python and points the scripts at it).
 *
 * It blocks SIGINT and SIGTERM and execs the venv's python with the same arguments: the blocked
 * mask survives exec, so the signals are held back from the interpreter's very first instruction
 * (before Python installs its own SIGINT handler, reads any .pth file or runs a line of the
 * script) until the script's signal layer (jlo_msgs_py/termination.py) has installed its
 * handlers and unblocks them; a signal that came meanwhile is handled then, with the
 * executable's own exit code. Without it the first 20-80 ms of a process (the interpreter's own
 * start-up, before site reads 00-jlo-early-signals.pth) ended it by the signal or with a
 * KeyboardInterrupt traceback (docs/signals.md).
 *
 * The python is the one beside this file (argv[0] as the kernel passes the interpreter of a
 * "#!" line, else /proc/self/exe).
 */
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int main(int argc, char **argv) {
    sigset_t set;
    char path[PATH_MAX];
    char *slash;
    (void)argc;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, NULL);
    if (argv[0] != NULL && strchr(argv[0], '/') != NULL && strlen(argv[0]) < sizeof path - 8) {
        strcpy(path, argv[0]);
    } else {
        ssize_t n = readlink("/proc/self/exe", path, sizeof path - 8);
        if (n <= 0) {
            perror("jlo-python: /proc/self/exe");
            return 127;
        }
        path[n] = '\0';
    }
    slash = strrchr(path, '/');
    strcpy(slash + 1, "python");
    argv[0] = path;
    execv(path, argv);
    perror(path);
    return 127;
}
