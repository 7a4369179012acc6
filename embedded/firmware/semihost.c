/* semihost.c: see semihost.h. */
#include "semihost.h"

static int Call(int op, void* arg) {
  register int r0 __asm__("r0") = op;
  register void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

static int Length(const char* s) {
  int n = 0;
  while (s[n] != 0) ++n;
  return n;
}

int semihost_open(const char* path, int mode) {
  uint32_t args[3];
  args[0] = (uint32_t)path;
  args[1] = (uint32_t)mode;
  args[2] = (uint32_t)Length(path);
  return Call(0x01, args);
}

int semihost_read(int handle, void* buf, int len) {
  uint32_t args[3];
  args[0] = (uint32_t)handle;
  args[1] = (uint32_t)buf;
  args[2] = (uint32_t)len;
  return len - Call(0x06, args);
}

int semihost_write(int handle, const void* buf, int len) {
  uint32_t args[3];
  args[0] = (uint32_t)handle;
  args[1] = (uint32_t)buf;
  args[2] = (uint32_t)len;
  return Call(0x05, args);
}

void semihost_close(int handle) {
  uint32_t args[1];
  args[0] = (uint32_t)handle;
  Call(0x02, args);
}

void semihost_puts(const char* text) { Call(0x04, (void*)text); }

void semihost_print_int(const char* label, long value) {
  char buf[24];
  int i = 22, neg = value < 0;
  unsigned long v = neg ? (unsigned long)(-value) : (unsigned long)value;
  buf[23] = 0;
  buf[22] = '\n';
  do {
    buf[--i] = (char)('0' + v % 10u);
    v /= 10u;
  } while (v != 0 && i > 1);
  if (neg) buf[--i] = '-';
  semihost_puts(label);
  semihost_puts(buf + i);
}

void semihost_exit(int ok) {
  /* ADP_Stopped_ApplicationExit (QEMU exits 0) or ADP_Stopped_RunTimeErrorUnknown (exits 1). */
  Call(0x18, (void*)(ok ? 0x20026u : 0x20023u));
  for (;;) {
  }
}
