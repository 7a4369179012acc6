/* replay_host_main.c: the replay of firmware/replay_main.c built for the host (stdio instead of
 * semihosting, no instruction counts): the same runtime and exported database, run where no
 * cross tools exist, so that the host test checks the runtime's commands without QEMU.
 * Usage: epc_replay_host DIR (reads DIR/replay_in.bin, writes DIR/replay_out.bin). */
#include <stdio.h>
#include <string.h>

#include "epc_database.h"
#include "epc_embedded/epc_query.h"

#define REPLAY_IN_MAGIC 0x52435045u
#define REPLAY_OUT_MAGIC 0x4F435045u
#define REPLAY_END_MAGIC 0x45435045u
#define REPLAY_VERSION 1u

static epc_workspace g_ws;

enum {
  kRecord = EPC_MAX_STATES + EPC_MAX_HORIZON * EPC_MAX_STATES +
            EPC_MAX_HORIZON * EPC_MAX_INPUTS + EPC_MAX_STATES + EPC_MAX_INPUTS
};

int main(int argc, char** argv) {
  char path[4096];
  uint32_t header[8], out_header[8], trailer[4];
  static float in_rec[kRecord];
  FILE *in, *out;
  uint32_t n, m, N, steps, step, record;
  int status;
  if (argc != 2) {
    fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  snprintf(path, sizeof path, "%s/replay_in.bin", argv[1]);
  in = fopen(path, "rb");
  snprintf(path, sizeof path, "%s/replay_out.bin", argv[1]);
  out = fopen(path, "wb");
  if (in == NULL || out == NULL) {
    fprintf(stderr, "replay: cannot open the replay files in %s\n", argv[1]);
    return 1;
  }
  if (fread(header, sizeof header, 1, in) != 1 || header[0] != REPLAY_IN_MAGIC ||
      header[1] != REPLAY_VERSION) {
    fprintf(stderr, "replay: replay_in.bin is not a replay file of this version\n");
    return 1;
  }
  n = header[2];
  m = header[3];
  N = header[4];
  steps = header[5];
  if (n != epc_database.n || m != epc_database.m || N != epc_database.horizon) {
    fprintf(stderr, "replay: replay_in.bin has other sizes than the linked database\n");
    return 1;
  }
  status = epc_init(&epc_database, EPC_DATABASE_FINGERPRINT_LO, EPC_DATABASE_FINGERPRINT_HI,
                    &g_ws);
  memset(out_header, 0, sizeof out_header);
  out_header[0] = REPLAY_OUT_MAGIC;
  out_header[1] = REPLAY_VERSION;
  out_header[2] = (uint32_t)status;
  out_header[3] = m;
  out_header[4] = 1; /* no instruction counts on the host */
  out_header[5] = 1;
  out_header[7] = EPC_CACHED_MATRICES;
  fwrite(out_header, sizeof out_header, 1, out);
  if (status != EPC_OK) {
    fprintf(stderr, "replay: epc_init: %s\n", epc_status_string((epc_status)status));
    fclose(out);
    return 1;
  }
  record = n + N * n + N * m + n + m;
  for (step = 0; step < steps; ++step) {
    float u[EPC_MAX_INPUTS];
    int32_t result[4 + EPC_MAX_INPUTS];
    const epc_step_info* info;
    if (fread(in_rec, sizeof(float), record, in) != record) {
      fprintf(stderr, "replay: replay_in.bin is truncated\n");
      return 1;
    }
    status = epc_query(&g_ws, in_rec, in_rec + n, in_rec + n + N * n, in_rec + n + N * n + N * m,
                       in_rec + n + N * n + N * m + n, u);
    info = epc_last_step(&g_ws);
    result[0] = status;
    result[1] = info->index;
    result[2] = info->candidates;
    result[3] = 0;
    memcpy(result + 4, u, m * sizeof(float));
    fwrite(result, sizeof(int32_t), 4 + m, out);
  }
  trailer[0] = REPLAY_END_MAGIC;
  trailer[1] = steps;
  trailer[2] = 0;
  trailer[3] = (uint32_t)sizeof g_ws;
  fwrite(trailer, sizeof trailer, 1, out);
  fclose(out);
  fclose(in);
  return 0;
}
