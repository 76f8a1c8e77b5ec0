/* The emulator images' start-up services (startup.c), exit codes (read by
 * harness/embedded.py) and the step driver's leaf tables. */
#ifndef QUADCBF_TARGET_H
#define QUADCBF_TARGET_H

#define EXIT_OK 0
#define EXIT_FAULT 2         /* a CPU exception: bad memory access, undefined instruction… */
#define EXIT_STATUS 3        /* the generated function returned non-zero; step_driver.c:
                              * the step's init or a parameter was refused */
#define EXIT_QP 4            /* a QP did not fit the static QP workspace (qp_daqp.c) */
#define EXIT_STACK 5         /* the stack ran past its region */
#define EXIT_IO 6            /* semihosting file error, or a buffer too small */
#define STACK_PAINT 0x5AC3A55Au

/* One scalar field of a struct step_driver.c fills or writes: its offset in the struct
 * (base 0: the step's input or output, 1: its state), size and kind. */
typedef struct {
  unsigned offset;
  unsigned char size, kind, base;
} leaf;
#define LEAF_REAL 0     /* double */
#define LEAF_SIGNED 1   /* a signed integer or an enum with a negative value */
#define LEAF_UNSIGNED 2 /* an unsigned integer or enum */

int sh_open(const char* name, int mode);  /* mode 1 "rb", 5 "wb" */
int sh_read(int fd, void* buf, unsigned n);
int sh_write(int fd, const void* buf, unsigned n);
int sh_flen(int fd);
void sh_close(int fd);
void sh_exit(int code) __attribute__((noreturn));
void stack_paint(void);
unsigned stack_used_bytes(void);
int stack_overflowed(void);

#endif
