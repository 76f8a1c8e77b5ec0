#include <stdint.h>
#include "arena.h"

#ifndef QUADCBF_ARENA_BYTES
#define QUADCBF_ARENA_BYTES (256 * 1024)
#endif

/* What a request that does not fit falls back on: the heap, or with QUADCBF_ARENA_NO_HEAP
 * (the bare-metal images of harness/embedded.py, which have none) a failed allocation. */
#ifdef QUADCBF_ARENA_NO_HEAP
#define heap_malloc(n) ((void)(n), (void*)0)
#define heap_free(p) ((void)(p))
#else
void* __real_malloc(size_t n);
void __real_free(void* p);
#define heap_malloc __real_malloc
#define heap_free __real_free
#endif

static _Alignas(16) unsigned char arena[QUADCBF_ARENA_BYTES];
static size_t top, live, high, fallbacks;

/* Bump allocation; the whole block is released when the last live block is freed, which
 * happens at the end of every QP solve. Single-threaded, like the control loop. */
void* __wrap_malloc(size_t n) {
  size_t need = (n + 15u) & ~(size_t)15u;
  if (need <= QUADCBF_ARENA_BYTES - top) {
    void* p = arena + top;
    top += need;
    live++;
    if (top > high) high = top;
    return p;
  }
  fallbacks++;
  return heap_malloc(n);
}

void __wrap_free(void* p) {
  unsigned char* c = (unsigned char*)p;
  if (c >= arena && c < arena + QUADCBF_ARENA_BYTES) {
    if (--live == 0) top = 0;
  } else {
    heap_free(p);
  }
}

void quadcbf_arena_stats(size_t* high_water_bytes, size_t* heap_fallbacks, size_t* capacity) {
  *high_water_bytes = high;
  *heap_fallbacks = fallbacks;
  *capacity = QUADCBF_ARENA_BYTES;
}
