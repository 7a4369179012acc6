/* replay_main.c: the QEMU replay firmware. Reads a recorded host run (per control step: x0, the
 * reference window, the nominal inputs, c~ and u_p) from the host file replay_in.bin through
 * semihosting, runs epc_query on each step against the database linked into flash, and writes
 * each command, controller index, status and the SysTick ticks the query took to
 * replay_out.bin. Run with `-icount` the ticks count instructions (see calibration below), not
 * cycles: QEMU models neither flash wait states nor the FPU pipeline. */
#include <stdint.h>

#include "epc_database.h"
#include "epc_embedded/epc_query.h"
#include "semihost.h"

#define REPLAY_IN_MAGIC 0x52435045u   /* "EPCR" */
#define REPLAY_OUT_MAGIC 0x4F435045u  /* "EPCO" */
#define REPLAY_END_MAGIC 0x45435045u  /* "EPCE" */
#define REPLAY_VERSION 1u

#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)

uint32_t stack_high_water_bytes(void);

static epc_workspace g_ws;

enum {
  kN = EPC_MAX_STATES,
  kM = EPC_MAX_INPUTS,
  kH = EPC_MAX_HORIZON,
  kRecord = kN + kH * kN + kH * kM + kN + kM
};
static float g_in[kRecord];

static uint32_t Now(void) { return SYST_CVR; }
static uint32_t Elapsed(uint32_t start, uint32_t end) { return (start - end) & 0xFFFFFFu; }

/* 2 * count + 2 instructions. */
static void __attribute__((noinline)) Spin(uint32_t count) {
  __asm__ volatile(
      "1: subs %0, %0, #1\n"
      "   bne 1b\n"
      : "+r"(count)
      :
      : "cc");
}

int main(void) {
  uint32_t header[8], out_header[8], trailer[4];
  uint32_t t0, t1, step, steps, n, m, N, calib_ticks, init_ticks;
  int in, out, status;
  const uint32_t calib_loops = 100000u;

  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0u;
  SYST_CSR = 5u; /* enabled, processor clock, no interrupt */

  t0 = Now();
  Spin(calib_loops);
  t1 = Now();
  calib_ticks = Elapsed(t0, t1);

  in = semihost_open("replay_in.bin", 1);
  out = semihost_open("replay_out.bin", 5);
  if (in < 0 || out < 0) {
    semihost_puts("firmware: cannot open replay_in.bin / replay_out.bin\n");
    return 1;
  }
  if (semihost_read(in, header, sizeof header) != (int)sizeof header ||
      header[0] != REPLAY_IN_MAGIC || header[1] != REPLAY_VERSION) {
    semihost_puts("firmware: replay_in.bin is not a replay file of this version\n");
    return 1;
  }
  n = header[2];
  m = header[3];
  N = header[4];
  steps = header[5];
  if (n != epc_database.n || m != epc_database.m || N != epc_database.horizon) {
    semihost_puts("firmware: replay_in.bin has other sizes than the linked database\n");
    return 1;
  }

  t0 = Now();
  status = epc_init(&epc_database, EPC_DATABASE_FINGERPRINT_LO, EPC_DATABASE_FINGERPRINT_HI,
                    &g_ws);
  t1 = Now();
  init_ticks = Elapsed(t0, t1);
  out_header[0] = REPLAY_OUT_MAGIC;
  out_header[1] = REPLAY_VERSION;
  out_header[2] = (uint32_t)status;
  out_header[3] = m;
  out_header[4] = calib_ticks;
  out_header[5] = 2u * calib_loops + 2u;
  out_header[6] = init_ticks;
  out_header[7] = EPC_CACHED_MATRICES;
  semihost_write(out, out_header, sizeof out_header);
  if (status != EPC_OK) {
    semihost_puts("firmware: epc_init: ");
    semihost_puts(epc_status_string((epc_status)status));
    semihost_puts("\n");
    semihost_close(out);
    return 1;
  }

  {
    const uint32_t record = n + N * n + N * m + n + m;
    for (step = 0; step < steps; ++step) {
      float u[kM];
      int32_t result[4 + kM];
      const epc_step_info* info;
      uint32_t j;
      if (semihost_read(in, g_in, (int)(record * sizeof(float))) !=
          (int)(record * sizeof(float))) {
        semihost_puts("firmware: replay_in.bin is truncated\n");
        return 1;
      }
      t0 = Now();
      status = epc_query(&g_ws, g_in, g_in + n, g_in + n + N * n, g_in + n + N * n + N * m,
                         g_in + n + N * n + N * m + n, u);
      t1 = Now();
      info = epc_last_step(&g_ws);
      result[0] = status;
      result[1] = info->index;
      result[2] = info->candidates;
      result[3] = (int32_t)Elapsed(t0, t1);
      for (j = 0; j < m; ++j) {
        union {
          float f;
          int32_t i;
        } bits;
        bits.f = u[j];
        result[4 + j] = bits.i;
      }
      semihost_write(out, result, (int)((4 + m) * sizeof(int32_t)));
    }
  }
  trailer[0] = REPLAY_END_MAGIC;
  trailer[1] = steps;
  trailer[2] = stack_high_water_bytes();
  trailer[3] = (uint32_t)sizeof g_ws;
  semihost_write(out, trailer, sizeof trailer);
  semihost_close(out);
  semihost_close(in);
  semihost_print_int("firmware: steps replayed ", (long)steps);
  semihost_print_int("firmware: stack high-water bytes ", (long)trailer[2]);
  semihost_print_int("firmware: workspace bytes ", (long)trailer[3]);
  return 0;
}
