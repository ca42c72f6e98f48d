/* The floor of the external controller's transport: a bare pipe ping-pong of the protocol's
 * frame sizes between two processes, the parent writing 8 (1 + 5 N) bytes and the child
 * answering 8 N, as cobot-track and an external controller do every control step.
 *
 *   cc -O2 -o pingpong pingpong.c && ./pingpong N STEPS     (prints ns per round trip)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <sys/wait.h>

static void full(int fd, char *b, size_t len, int rd) {
    size_t k = 0;
    while (k < len) {
        ssize_t r = rd ? read(fd, b + k, len - k) : write(fd, b + k, len - k);
        if (r <= 0) exit(1);
        k += (size_t)r;
    }
}

int main(int argc, char **argv) {
    int n = argc > 1 ? atoi(argv[1]) : 2, steps = argc > 2 ? atoi(argv[2]) : 20000;
    size_t out = 8 * (1 + 5 * n), back = 8 * n;
    int down[2], up[2];
    char buf[8 * (1 + 5 * 64)];
    if (n < 1 || n > 64 || pipe(down) || pipe(up)) return 1;
    pid_t pid = fork();
    if (pid == 0) {
        for (int i = 0; i < steps; i++) {
            full(down[0], buf, out, 1);
            full(up[1], buf, back, 0);
        }
        _exit(0);
    }
    memset(buf, 0, sizeof buf);
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int i = 0; i < steps; i++) {
        full(down[1], buf, out, 0);
        full(up[0], buf, back, 1);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    waitpid(pid, NULL, 0);
    printf("%.1f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / steps);
    return 0;
}
