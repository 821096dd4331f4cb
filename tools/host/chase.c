/* A pointer chase through a random cycle of 2^22 entries (16 MB), for tools/host_probe.sh:
 * each load waits for the one before, so it measures memory latency, alone and side by
 * side with a second copy. Usage: chase N (N loads). */
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv) {
    if (argc < 2) return 2;
    long n = atol(argv[1]);
    size_t len = (size_t)1 << 22;
    unsigned *p = malloc(len * sizeof *p);
    if (!p) return 1;
    for (size_t i = 0; i < len; i++) p[i] = (unsigned)i;
    srand(1);
    for (size_t i = len - 1; i > 0; i--) {
        size_t j = (size_t)rand() % i;
        unsigned t = p[i];
        p[i] = p[j];
        p[j] = t;
    }
    unsigned x = 0;
    for (long i = 0; i < n; i++) x = p[x];
    printf("%u\n", x);
    return 0;
}
