/* A floating-point loop with no memory traffic (32 independent multiply-add chains), for
 * tools/host_probe.sh: run alone and two copies side by side, it tells how much one vCPU
 * slows the other down when both compute. Usage: fp_loop N M C (N passes, x <- x*M + C). */
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv) {
    if (argc < 4) return 2;
    long n = atol(argv[1]);
    double m = atof(argv[2]), c = atof(argv[3]), a[32];
    for (int k = 0; k < 32; k++) a[k] = 1.0 + k * 1e-3;
    for (long i = 0; i < n; i++)
        for (int k = 0; k < 32; k++) a[k] = a[k] * m + c;
    double s = 0;
    for (int k = 0; k < 32; k++) s += a[k];
    printf("%f\n", s);
    return 0;
}
