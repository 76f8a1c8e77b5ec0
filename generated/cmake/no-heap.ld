/* Given to the linker as an input file, this script adds to its default one: an image that
 * defines newlib's allocator or printf, by the symbols they cannot do without, does not
 * link (not `malloc` itself: under --wrap=malloc the name means __wrap_malloc here).
 * Written by `quadcbf generate` (codegen/library.py); used by CMakeLists.txt's
 * quadcbf_freestanding. */
ASSERT(!DEFINED(_malloc_r) && !DEFINED(_free_r) && !DEFINED(_sbrk_r) && !DEFINED(printf)
       && !DEFINED(_printf_r) && !DEFINED(_vfprintf_r),
       "quadcbf: the image pulls in the C library's heap or printf (malloc/free/printf)")
