/* Images for QEMU's mps2-an500 (Cortex-M7) and mps2-an386 (Cortex-M4): code and constants in
 * the 4 MB SSRAM at 0, RAM in the 4 MB SSRAM at 0x20000000. No heap: there is no sbrk, and
 * the image must not define the C library's allocator or stdio. */
MEMORY {
  CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
STACK_BYTES = 256K;
ENTRY(quadcbf_reset)
SECTIONS {
  .text : {
    KEEP(*(.vectors))
    *(.text .text.*)
    *(.rodata .rodata.*)
  } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data : { _data = .; *(.data .data.*) . = ALIGN(4); _edata = .; } > RAM AT > CODE
  _data_load = LOADADDR(.data);
  .bss (NOLOAD) : { _bss = .; *(.bss .bss.* COMMON) . = ALIGN(8); _ebss = .; } > RAM
  /* The driver's sample buffers: the caller's memory, not the controller's. */
  .harness (NOLOAD) : { *(.harness) } > RAM
  .stack (NOLOAD) : { . = ALIGN(8); _stack_bottom = .; . += STACK_BYTES; _stack_top = .; } > RAM
}
/* The C library's allocator and printf, by the symbols they cannot do without. */
ASSERT(!DEFINED(_malloc_r) && !DEFINED(_free_r) && !DEFINED(_sbrk_r) && !DEFINED(printf)
       && !DEFINED(_printf_r) && !DEFINED(_vfprintf_r),
       "quadcbf: the image pulls in the C library's heap or printf (malloc/free/printf)")
