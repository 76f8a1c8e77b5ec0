/* Bare-metal start-up of the emulator images: vector table, reset, faults, and the few
 * ARM semihosting calls (files and exit) the driver needs. QEMU runs with
 * -semihosting-config enable=on,target=native, so file names are the host's. */
#include <stdint.h>
#include "target.h"

extern uint32_t _data, _edata, _data_load, _bss, _ebss, _stack_bottom, _stack_top;
int main(void);

static int semihost(int op, void* arg) {
  register int r0 __asm__("r0") = op;
  register void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

int sh_open(const char* name, int mode) {
  int len = 0;
  while (name[len]) len++;
  uintptr_t block[3] = {(uintptr_t)name, (uintptr_t)mode, (uintptr_t)len};
  return semihost(0x01, block);
}

/* SYS_READ/SYS_WRITE return the number of bytes NOT transferred. */
int sh_read(int fd, void* buf, unsigned n) {
  uintptr_t block[3] = {(uintptr_t)fd, (uintptr_t)buf, n};
  return semihost(0x06, block);
}

int sh_write(int fd, const void* buf, unsigned n) {
  uintptr_t block[3] = {(uintptr_t)fd, (uintptr_t)buf, n};
  return semihost(0x05, block);
}

int sh_flen(int fd) {
  uintptr_t block[1] = {(uintptr_t)fd};
  return semihost(0x0C, block);
}

void sh_close(int fd) {
  uintptr_t block[1] = {(uintptr_t)fd};
  semihost(0x02, block);
}

void sh_exit(int code) {  /* SYS_EXIT_EXTENDED: QEMU exits with `code` */
  uintptr_t block[2] = {0x20026u /* ADP_Stopped_ApplicationExit */, (uintptr_t)code};
  semihost(0x20, block);
  for (;;) {}
}

void stack_paint(void) {
  uint32_t* sp = (uint32_t*)__builtin_frame_address(0) - 16;
  for (uint32_t* p = &_stack_bottom; p < sp; p++) *p = STACK_PAINT;
}

unsigned stack_used_bytes(void) {
  const uint32_t* p = &_stack_bottom;
  while (p < &_stack_top && *p == STACK_PAINT) p++;
  return (unsigned)((uintptr_t)&_stack_top - (uintptr_t)p);
}

int stack_overflowed(void) { return _stack_bottom != STACK_PAINT; }

static void fault(void) { sh_exit(EXIT_FAULT); }

void quadcbf_reset(void) {
  *(volatile uint32_t*)0xE000ED88u |= 0xFu << 20;  /* CPACR: FPU on before any FP code */
  __asm__ volatile("dsb\n\tisb" ::: "memory");
  for (uint32_t *s = &_data_load, *d = &_data; d < &_edata;) *d++ = *s++;
  for (uint32_t* d = &_bss; d < &_ebss;) *d++ = 0;
  sh_exit(main());
}

/* Initial stack, reset, then NMI, HardFault, MemManage, BusFault, UsageFault, … : every
 * exception is a fault here (the driver enables no interrupt). */
__attribute__((section(".vectors"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))&_stack_top, quadcbf_reset, fault, fault, fault, fault, fault, fault,
    fault, fault, fault, fault, fault, fault, fault, fault};
