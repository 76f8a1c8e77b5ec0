/* Static arena behind malloc/free for the QP solver linked into the generated MPC.
 * CasADi's generated DAQP interface calls setup_daqp()/free_daqp_*() on every solve;
 * the build links with -Wl,--wrap=malloc,--wrap=free so those calls are served from this
 * fixed block: no heap in the solve. */
#include <stddef.h>

/* High-water mark of the arena in bytes, and how many requests did not fit (served by the
 * heap instead; 0 in a correct configuration). */
void quadcbf_arena_stats(size_t* high_water_bytes, size_t* heap_fallbacks, size_t* capacity);
