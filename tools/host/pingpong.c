/* Two threads pass a cache line back and forth (an atomic counter each bumps in turn), for
 * tools/host_probe.sh: the round trip is the latency of a line moving between the two
 * vCPUs' caches (about 100 ns between cores that share an L3). */
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <time.h>
static _Atomic long flag __attribute__((aligned(128)));
static const long rounds = 2000000;
static void *pong(void *arg) {
    (void)arg;
    for (long i = 0; i < rounds; i++) {
        while (atomic_load_explicit(&flag, memory_order_acquire) != 2 * i + 1) {}
        atomic_store_explicit(&flag, 2 * i + 2, memory_order_release);
    }
    return 0;
}
int main(void) {
    pthread_t t;
    struct timespec s, e;
    pthread_create(&t, 0, pong, 0);
    clock_gettime(CLOCK_MONOTONIC, &s);
    for (long i = 0; i < rounds; i++) {
        atomic_store_explicit(&flag, 2 * i + 1, memory_order_release);
        while (atomic_load_explicit(&flag, memory_order_acquire) != 2 * i + 2) {}
    }
    clock_gettime(CLOCK_MONOTONIC, &e);
    pthread_join(t, 0);
    printf("round trip %.1f ns\n", ((e.tv_sec - s.tv_sec) * 1e9 + (e.tv_nsec - s.tv_nsec)) / rounds);
    return 0;
}
