/* semihost.h: ARM semihosting calls (bkpt 0xAB) for the QEMU replay firmware: host files,
 * console text and the exit code. Not part of the runtime: a flight build has no host. */
#ifndef EPC_FIRMWARE_SEMIHOST_H_
#define EPC_FIRMWARE_SEMIHOST_H_

#include <stdint.h>

/** Opens `path` on the host; `mode` 1 = "rb", 5 = "wb". @returns a handle, or -1. */
int semihost_open(const char* path, int mode);
/** Reads `len` bytes. @returns the number of bytes read. */
int semihost_read(int handle, void* buf, int len);
/** Writes `len` bytes. @returns 0 when all were written. */
int semihost_write(int handle, const void* buf, int len);
/** Closes a handle. */
void semihost_close(int handle);
/** Prints a NUL-terminated string on the host's console. */
void semihost_puts(const char* text);
/** Prints `label`, then `value` in decimal, then a newline. */
void semihost_print_int(const char* label, long value);
/** Ends the emulation: QEMU exits with 0 when `ok`, 1 otherwise. */
void semihost_exit(int ok) __attribute__((noreturn));

#endif /* EPC_FIRMWARE_SEMIHOST_H_ */
