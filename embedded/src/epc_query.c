/*
 * epc_query.c: the database query of Alg. 6.2 on a microcontroller (see epc_query.h for the
 * maths). Single precision on the control path; the fixed matrices are built in double at
 * start-up because the condensed Hessian's factor in float would cost accuracy once, for every
 * step. The evaluation of one candidate follows KktQuery's setup path (kkt_query.hpp), so the
 * decisions are those of the host's query up to rounding.
 */
#include "epc_embedded/epc_query.h"

#include <math.h>
#include <string.h>

/* Finite without libm: NaN fails the first test, +-Inf the second. */
static int IsFinite(float x) { return x == x && (x - x) == 0.0f; }

static int AllFinite(const float* x, int count) {
  int i;
  for (i = 0; i < count; ++i) {
    if (!IsFinite(x[i])) return 0;
  }
  return 1;
}

const char* epc_status_string(epc_status status) {
  switch (status) {
    case EPC_OK:
      return "ok";
    case EPC_SAFETY:
      return "no database entry passed the KKT test: safety controller";
    case EPC_BAD_INPUT:
      return "non-finite input (state, reference or offset): safe command u*";
    case EPC_NOT_READY:
      return "workspace not initialized by epc_init: safe command u*";
    case EPC_ERR_NULL:
      return "null database or workspace";
    case EPC_ERR_MAGIC:
      return "not an exported epc database (wrong magic word)";
    case EPC_ERR_VERSION:
      return "database exported for another layout version";
    case EPC_ERR_SIZES:
      return "database sizes inconsistent or beyond this build's EPC_MAX_* limits";
    case EPC_ERR_PROBLEM:
      return "database built for another problem (fingerprint differs)";
    case EPC_ERR_ACTIVE_SET:
      return "an active set is unsorted, out of range, two-sided or too large";
    case EPC_ERR_SUCCESSORS:
      return "a successor index is out of range";
    case EPC_ERR_CHECKSUM:
      return "database content does not match its checksum (corrupted)";
    case EPC_ERR_DATA:
      return "a weight, bound, tolerance or matrix entry is not finite or not valid";
    case EPC_ERR_HESSIAN:
      return "the condensed Hessian is not positive definite";
    case EPC_ERR_CACHE:
      return "cached matrices do not match this build's EPC_CACHED_MATRICES";
  }
  return "unknown status";
}

/* ---- checksum ---- */

static uint32_t FnvByte(uint32_t h, uint8_t b) { return (h ^ b) * 16777619u; }

static uint32_t FnvU16(uint32_t h, uint16_t v) {
  h = FnvByte(h, (uint8_t)(v & 0xffu));
  return FnvByte(h, (uint8_t)(v >> 8));
}

static uint32_t FnvU32(uint32_t h, uint32_t v) {
  int i;
  for (i = 0; i < 4; ++i) h = FnvByte(h, (uint8_t)((v >> (8 * i)) & 0xffu));
  return h;
}

static uint32_t FnvFloats(uint32_t h, const float* x, long count) {
  long i;
  if (x == 0) return FnvU32(h, 0xffffffffu);
  for (i = 0; i < count; ++i) {
    uint32_t bits;
    memcpy(&bits, &x[i], sizeof bits);
    h = FnvU32(h, bits);
  }
  return h;
}

static uint32_t FnvBytes(uint32_t h, const uint8_t* x, long count) {
  long i;
  if (x == 0) return FnvU32(h, 0xffffffffu);
  for (i = 0; i < count; ++i) h = FnvByte(h, x[i]);
  return h;
}

/* Rows of a per-step array: 1 when its EPC_CONSTANT_* bit is set, else N. */
static long Rows(const epc_db* db, unsigned bit) {
  return (db->constant_rows & bit) ? 1 : (long)db->horizon;
}

/* Bytes of entry i in active_rows, its stored successors and its successor count (with the
 * implicit self-loop of the runs encoding). */
static void EntryLengths(const epc_db* db, int i, long* row_bytes, int* stored, int* total) {
  if (db->encoding == EPC_ENCODING_RUNS) {
    const int h = db->active_set_sizes[i];
    *row_bytes = 2 * (h & 7);
    *stored = h >> 4;
    *total = *stored + ((h >> 3) & 1);
  } else {
    *row_bytes = db->active_set_sizes[i];
    *stored = db->successor_counts[i];
    *total = *stored;
  }
}

uint32_t epc_db_checksum(const epc_db* db) {
  const long n = db->n, m = db->m, N = db->horizon, nb = db->num_bounded, K = db->num_entries;
  const long nv = m * N, ns = nb * N, np = ns + nv;
  long rows = 0, succ = 0, i;
  uint32_t h = 2166136261u;
  h = FnvU32(h, db->magic);
  h = FnvU32(h, db->version);
  h = FnvU32(h, db->fingerprint_lo);
  h = FnvU32(h, db->fingerprint_hi);
  h = FnvU16(h, db->n);
  h = FnvU16(h, db->m);
  h = FnvU16(h, db->horizon);
  h = FnvU16(h, db->num_bounded);
  h = FnvU16(h, db->num_entries);
  h = FnvU16(h, db->max_active);
  h = FnvU16(h, db->ordering);
  h = FnvU16(h, db->max_candidates);
  h = FnvU16(h, db->track_input_reference);
  h = FnvU16(h, db->successor_index_bytes);
  h = FnvU16(h, db->encoding);
  h = FnvU16(h, db->constant_rows);
  h = FnvFloats(h, &db->primal_tolerance, 1);
  h = FnvFloats(h, &db->dual_tolerance, 1);
  h = FnvFloats(h, &db->dependency_tolerance, 1);
  h = FnvFloats(h, db->x_nominal, n);
  h = FnvFloats(h, db->u_nominal, m);
  h = FnvFloats(h, db->A, n * n);
  h = FnvFloats(h, db->B, n * m);
  h = FnvFloats(h, db->q_diag, Rows(db, EPC_CONSTANT_Q) * n);
  h = FnvFloats(h, db->r_diag, Rows(db, EPC_CONSTANT_R) * m);
  h = FnvBytes(h, db->bounded_states, nb);
  h = FnvFloats(h, db->state_lower, Rows(db, EPC_CONSTANT_STATE_BOUNDS) * nb);
  h = FnvFloats(h, db->state_upper, Rows(db, EPC_CONSTANT_STATE_BOUNDS) * nb);
  h = FnvFloats(h, db->input_lower, Rows(db, EPC_CONSTANT_INPUT_BOUNDS) * m);
  h = FnvFloats(h, db->input_upper, Rows(db, EPC_CONSTANT_INPUT_BOUNDS) * m);
  h = FnvBytes(h, db->active_set_sizes, K);
  h = FnvBytes(h, db->successor_counts, db->encoding == EPC_ENCODING_RUNS ? 0 : K);
  if (db->active_set_sizes != 0 && (db->successor_counts != 0 || db->encoding != 0)) {
    for (i = 0; i < K; ++i) {
      long bytes;
      int stored, total;
      EntryLengths(db, (int)i, &bytes, &stored, &total);
      rows += bytes;
      succ += stored;
    }
  }
  h = FnvBytes(h, db->active_rows, rows);
  h = FnvBytes(h, db->successors, succ * (long)db->successor_index_bytes);
  if (db->L != 0) {
    h = FnvFloats(h, db->L, nv * nv);
    h = FnvFloats(h, db->W, np * nv);
    h = FnvFloats(h, db->SB, ns * nv);
    h = FnvFloats(h, &db->h_diag_max, 1);
  }
  return h;
}

/* ---- start-up ---- */

static int DecodeRow(int row, int ns, int nv, int* pair, int* upper) {
  if (row < 0 || row >= 2 * (ns + nv)) return 0;
  if (row < 2 * ns) {
    *upper = row < ns;
    *pair = row < ns ? row : row - ns;
  } else {
    const int j = row - 2 * ns;
    *upper = j < nv;
    *pair = ns + (j < nv ? j : j - nv);
  }
  return 1;
}

static int Successor(const epc_db* db, long position) {
  if (db->successor_index_bytes == 1) return db->successors[position];
  return (int)db->successors[2 * position] | ((int)db->successors[2 * position + 1] << 8);
}

/* The rows of entry i (unsorted for runs) into `rows`. @returns |a_i|, or -1 when it is not a
 * valid encoding (a run out of range, more than `capacity` rows). */
static int EntryRows(const epc_db* db, const uint16_t* set_offset, int i, uint8_t* rows,
                     int capacity) {
  const uint8_t* at = db->active_rows + set_offset[i];
  const int nb = db->num_bounded, m = db->m, N = db->horizon;
  const int ns = nb * N, nv = m * N;
  int k = 0, r, t;
  if (db->encoding != EPC_ENCODING_RUNS) {
    k = db->active_set_sizes[i];
    if (k > capacity) return -1;
    for (t = 0; t < k; ++t) rows[t] = at[t];
    return k;
  }
  for (r = 0; r < (db->active_set_sizes[i] & 7); ++r) {
    const int group = at[2 * r] >> 4, k0 = at[2 * r] & 15, len = at[2 * r + 1] + 1;
    const int side = group / (nb + m), channel = group % (nb + m);
    if (side > 1 || k0 + len > N || k + len > capacity) return -1;
    for (t = k0; t < k0 + len; ++t) {
      if (channel < nb) {
        const int p = t * nb + channel;
        rows[k++] = (uint8_t)(side == 0 ? p : ns + p);
      } else {
        const int j = t * m + channel - nb;
        rows[k++] = (uint8_t)(2 * ns + (side == 0 ? j : nv + j));
      }
    }
  }
  return k;
}

static epc_status CheckDatabase(const epc_db* db, epc_workspace* ws) {
  const int n = db->n, m = db->m, N = db->horizon, nb = db->num_bounded, K = db->num_entries;
  int i, j;
  long rows = 0, succ = 0;
  if (n < 1 || n > EPC_MAX_STATES || m < 1 || m > EPC_MAX_INPUTS || N < 1 ||
      N > EPC_MAX_HORIZON || nb > EPC_MAX_BOUNDED_STATES || nb > n || K < 1 ||
      K > EPC_MAX_ENTRIES || db->max_active > EPC_MAX_ACTIVE || db->max_active > m * N ||
      (db->successor_index_bytes != 1 && db->successor_index_bytes != 2) ||
      (db->successor_index_bytes == 1 && K > 256)) {
    return EPC_ERR_SIZES;
  }
  if (db->ordering != EPC_ORDER_MARKOV && db->ordering != EPC_ORDER_MARKOV_SIMPLIFIED) {
    return EPC_ERR_DATA;
  }
  if (db->encoding != EPC_ENCODING_ROWS &&
      (db->encoding != EPC_ENCODING_RUNS || nb + m > 8 || N > 16)) {
    return EPC_ERR_SIZES;
  }
  if (!db->x_nominal || !db->u_nominal || !db->A || !db->B || !db->q_diag || !db->r_diag ||
      (nb > 0 && (!db->bounded_states || !db->state_lower || !db->state_upper)) ||
      !db->input_lower || !db->input_upper || !db->active_set_sizes || !db->active_rows ||
      (db->encoding == EPC_ENCODING_ROWS && !db->successor_counts) || !db->successors) {
    return EPC_ERR_NULL;
  }
  if ((db->L != 0) != (EPC_CACHED_MATRICES != 0) || (db->L != 0 && (!db->W || !db->SB))) {
    return EPC_ERR_CACHE;
  }
  for (i = 0; i < K; ++i) {
    long bytes;
    int stored, total;
    EntryLengths(db, i, &bytes, &stored, &total);
    ws->set_offset[i] = (uint16_t)rows;
    ws->succ_offset[i] = (uint16_t)succ;
    rows += bytes;
    succ += stored;
    if (rows > 65535 || succ > 65535) return EPC_ERR_SIZES;
  }
  ws->set_offset[K] = (uint16_t)rows;
  ws->succ_offset[K] = (uint16_t)succ;
  if (epc_db_checksum(db) != db->checksum) return EPC_ERR_CHECKSUM;
  if (!IsFinite(db->primal_tolerance) || !(db->primal_tolerance > 0.0f) ||
      !IsFinite(db->dual_tolerance) || !(db->dual_tolerance > 0.0f) ||
      !(db->dependency_tolerance > 0.0f) || !(db->dependency_tolerance < 1.0f) ||
      !AllFinite(db->x_nominal, n) || !AllFinite(db->u_nominal, m) ||
      !AllFinite(db->A, n * n) || !AllFinite(db->B, n * m) ||
      !AllFinite(db->q_diag, (int)Rows(db, EPC_CONSTANT_Q) * n) ||
      !AllFinite(db->r_diag, (int)Rows(db, EPC_CONSTANT_R) * m) || db->constant_rows > 15u) {
    return EPC_ERR_DATA;
  }
  for (i = 0; i < Rows(db, EPC_CONSTANT_Q) * n; ++i) {
    if (db->q_diag[i] < 0.0f) return EPC_ERR_DATA;
  }
  for (i = 0; i < Rows(db, EPC_CONSTANT_R) * m; ++i) {
    if (!(db->r_diag[i] > 0.0f)) return EPC_ERR_DATA;
  }
  for (i = 0; i < Rows(db, EPC_CONSTANT_INPUT_BOUNDS) * m; ++i) {
    if (!(db->input_lower[i] <= db->input_upper[i])) return EPC_ERR_DATA;
  }
  for (i = 0; i < nb; ++i) {
    if (db->bounded_states[i] >= n) return EPC_ERR_DATA;
  }
  for (i = 0; i < Rows(db, EPC_CONSTANT_STATE_BOUNDS) * nb; ++i) {
    if (!(db->state_lower[i] <= db->state_upper[i])) return EPC_ERR_DATA;
  }
  /* Active sets: rows in range, one side per pair, at most max_active (and increasing when
   * stored as rows). */
  {
    const int ns = nb * N, nv = m * N;
    uint8_t* rw = ws->scratch.q.rows;
    for (i = 0; i < K; ++i) {
      const int k = EntryRows(db, ws->set_offset, i, rw, db->max_active);
      if (k < 0) return EPC_ERR_ACTIVE_SET;
      for (j = 0; j < k; ++j) {
        int pair = 0, upper = 0, l;
        if (!DecodeRow(rw[j], ns, nv, &pair, &upper)) return EPC_ERR_ACTIVE_SET;
        if (db->encoding == EPC_ENCODING_ROWS && j > 0 && rw[j] <= rw[j - 1]) {
          return EPC_ERR_ACTIVE_SET;
        }
        for (l = 0; l < j; ++l) {
          int p2 = -1, u2 = 0;
          DecodeRow(rw[l], ns, nv, &p2, &u2);
          if (p2 == pair) return EPC_ERR_ACTIVE_SET;
        }
      }
    }
  }
  for (j = ws->succ_offset[0]; j < ws->succ_offset[K]; ++j) {
    if (Successor(db, j) >= K) return EPC_ERR_SUCCESSORS;
  }
  return EPC_OK;
}

#if !EPC_CACHED_MATRICES
/* H = Bcal'Q Bcal + R, its factor L, W and S Bcal, in double; stored as float. */
static epc_status BuildMatrices(const epc_db* db, epc_workspace* ws) {
  const int n = ws->n, m = ws->m, N = ws->N, nb = ws->nb, nv = ws->nv, ns = ws->ns;
  double* H = ws->scratch.init.H;
  double* AkB = ws->scratch.init.AkB; /* block k: A^k B, n x m row-major */
  double* col = ws->scratch.init.col;
  const float* q = db->q_diag;
  const int qrows = (int)Rows(db, EPC_CONSTANT_Q), rrows = (int)Rows(db, EPC_CONSTANT_R);
  double hmax = 0.0;
  int i, j, k, a, b, l, p;
  for (i = 0; i < n; ++i) {
    for (a = 0; a < m; ++a) AkB[i * m + a] = db->B[i * m + a];
  }
  for (k = 1; k < N; ++k) {
    const double* prev = AkB + (k - 1) * n * m;
    double* cur = AkB + k * n * m;
    for (i = 0; i < n; ++i) {
      for (a = 0; a < m; ++a) {
        double s = 0.0;
        for (l = 0; l < n; ++l) s += (double)db->A[i * n + l] * prev[l * m + a];
        cur[i * m + a] = s;
      }
    }
  }
  /* H_{(j,a),(l,b)} = sum_{k >= max(j, l)} (A^{k-j}B)_{:a}' Q_{k+1} (A^{k-l}B)_{:b} + R. */
  for (j = 0; j < N; ++j) {
    for (l = 0; l <= j; ++l) {
      for (a = 0; a < m; ++a) {
        for (b = 0; b < m; ++b) {
          double s = 0.0;
          for (k = j; k < N; ++k) {
            const double* P = AkB + (k - j) * n * m;
            const double* R = AkB + (k - l) * n * m;
            for (i = 0; i < n; ++i) {
              s += P[i * m + a] * (double)q[(k % qrows) * n + i] * R[i * m + b];
            }
          }
          if (j == l && a == b) s += (double)db->r_diag[(j % rrows) * m + a];
          H[(j * m + a) * nv + (l * m + b)] = s;
          H[(l * m + b) * nv + (j * m + a)] = s;
        }
      }
    }
  }
  for (i = 0; i < nv; ++i) {
    if (fabs(H[i * nv + i]) > hmax) hmax = fabs(H[i * nv + i]);
  }
  /* In-place lower Cholesky. */
  for (j = 0; j < nv; ++j) {
    double d = H[j * nv + j];
    for (p = 0; p < j; ++p) d -= H[j * nv + p] * H[j * nv + p];
    if (!(d > 0.0)) return EPC_ERR_HESSIAN;
    d = sqrt(d);
    H[j * nv + j] = d;
    for (i = j + 1; i < nv; ++i) {
      double x = H[i * nv + j];
      for (p = 0; p < j; ++p) x -= H[i * nv + p] * H[j * nv + p];
      H[i * nv + j] = x / d;
    }
  }
  for (i = 0; i < nv; ++i) {
    for (j = 0; j < nv; ++j) ws->L_buf[i * nv + j] = j <= i ? (float)H[i * nv + j] : 0.0f;
  }
  /* S Bcal: row (k, s) holds (A^{k-j} B)_{S_s,:} in block column j <= k. */
  for (k = 0; k < N; ++k) {
    for (i = 0; i < nb; ++i) {
      const int st = db->bounded_states[i];
      float* row = ws->SB_buf + (k * nb + i) * nv;
      for (j = 0; j < N; ++j) {
        for (a = 0; a < m; ++a) {
          row[j * m + a] = j <= k ? (float)AkB[(k - j) * n * m + st * m + a] : 0.0f;
        }
      }
    }
  }
  /* W_p = L^-1 G_p' and the primal thresholds eps_p ||G_p||. */
  for (p = 0; p < ns + nv; ++p) {
    double norm2 = 0.0;
    if (p < ns) {
      const int kk = p / nb, st = db->bounded_states[p % nb];
      for (j = 0; j < N; ++j) {
        for (a = 0; a < m; ++a) {
          col[j * m + a] = j <= kk ? AkB[(kk - j) * n * m + st * m + a] : 0.0;
          norm2 += col[j * m + a] * col[j * m + a];
        }
      }
    } else {
      for (i = 0; i < nv; ++i) col[i] = 0.0;
      col[p - ns] = 1.0;
      norm2 = 1.0;
    }
    for (i = 0; i < nv; ++i) {
      double x = col[i];
      for (l = 0; l < i; ++l) x -= H[i * nv + l] * col[l];
      col[i] = x / H[i * nv + i];
      ws->W_buf[p * nv + i] = (float)col[i];
    }
    ws->threshold[p] = (float)((double)db->primal_tolerance * sqrt(norm2));
  }
  ws->dual_threshold = (float)(-(double)db->dual_tolerance * (1.0 + hmax));
  ws->L = ws->L_buf;
  ws->W = ws->W_buf;
  ws->SB = ws->SB_buf;
  return EPC_OK;
}
#endif

static epc_status InitWorkspace(const epc_db* db, uint32_t expected_fingerprint_lo,
                                uint32_t expected_fingerprint_hi, epc_workspace* ws) {
  epc_status st;
  if (db == 0) return EPC_ERR_NULL;
  if (db->magic != EPC_DB_MAGIC) return EPC_ERR_MAGIC;
  if (db->version != EPC_DB_VERSION) return EPC_ERR_VERSION;
  if ((expected_fingerprint_lo != 0 || expected_fingerprint_hi != 0) &&
      (db->fingerprint_lo != expected_fingerprint_lo ||
       db->fingerprint_hi != expected_fingerprint_hi)) {
    return EPC_ERR_PROBLEM;
  }
  st = CheckDatabase(db, ws);
  if (st != EPC_OK) return st;
  ws->db = db;
  ws->n = db->n;
  ws->m = db->m;
  ws->N = db->horizon;
  ws->nb = db->num_bounded;
  ws->nv = ws->m * ws->N;
  ws->ns = ws->nb * ws->N;
  ws->np = ws->ns + ws->nv;
  ws->K = db->num_entries;
#if EPC_CACHED_MATRICES
  {
    int p, j;
    if (!AllFinite(db->L, ws->nv * ws->nv) || !AllFinite(db->W, ws->np * ws->nv) ||
        !AllFinite(db->SB, ws->ns * ws->nv) || !IsFinite(db->h_diag_max)) {
      return EPC_ERR_DATA;
    }
    for (j = 0; j < ws->nv; ++j) {
      if (!(db->L[j * ws->nv + j] > 0.0f)) return EPC_ERR_HESSIAN;
    }
    ws->L = db->L;
    ws->W = db->W;
    ws->SB = db->SB;
    for (p = 0; p < ws->np; ++p) {
      float norm2 = 0.0f;
      if (p < ws->ns) {
        for (j = 0; j < ws->nv; ++j) norm2 += db->SB[p * ws->nv + j] * db->SB[p * ws->nv + j];
      } else {
        norm2 = 1.0f;
      }
      ws->threshold[p] = db->primal_tolerance * sqrtf(norm2);
    }
    ws->dual_threshold = -db->dual_tolerance * (1.0f + db->h_diag_max);
  }
#else
  st = BuildMatrices(db, ws);
  if (st != EPC_OK) return st;
#endif
  ws->previous = -1;
  memset(&ws->info, 0, sizeof ws->info);
  ws->info.index = -1;
  ws->info.previous = -1;
  return EPC_OK;
}

epc_status epc_init(const epc_db* db, uint32_t expected_fingerprint_lo,
                    uint32_t expected_fingerprint_hi, epc_workspace* ws) {
  epc_status st;
  if (ws == 0) return EPC_ERR_NULL;
  ws->ready = 0;
  st = InitWorkspace(db, expected_fingerprint_lo, expected_fingerprint_hi, ws);
  if (st != EPC_OK) {
    /* A refused database is forgotten: later queries must not read it (it may be gone). */
    ws->db = 0;
    ws->m = 0;
    return st;
  }
  ws->ready = 1;
  return EPC_OK;
}

void epc_reset(epc_workspace* ws) {
  if (ws != 0) ws->previous = -1;
}

const epc_step_info* epc_last_step(const epc_workspace* ws) { return &ws->info; }

/* ---- per step ---- */

/* u0 = -H^-1 h, y0 = G u0 and the bounds [lo, hi] of every pair (deviation coordinates). */
static void SetOffsets(epc_workspace* ws, const float* x0, const float* r, const float* u_ref,
                       const float* c_tilde, const float* u_p) {
  const epc_db* db = ws->db;
  const int n = ws->n, m = ws->m, N = ws->N, nb = ws->nb, nv = ws->nv, ns = ws->ns;
  const float* A = db->A;
  const float* L = ws->L;
  const int track = db->track_input_reference && u_ref != 0;
  const int qrows = (int)Rows(db, EPC_CONSTANT_Q), rrows = (int)Rows(db, EPC_CONSTANT_R);
  const int xrows = (int)Rows(db, EPC_CONSTANT_STATE_BOUNDS);
  const int urows = (int)Rows(db, EPC_CONSTANT_INPUT_BOUNDS);
  int i, j, k, l;
  /* Free response c_1 = A xbar0 + c~, c_{k+1} = A c_k + c~. */
  for (i = 0; i < n; ++i) ws->e[i] = x0[i] - db->x_nominal[i];
  for (k = 0; k < N; ++k) {
    const float* prev = k == 0 ? ws->e : ws->c + (k - 1) * n;
    float* cur = ws->c + k * n;
    for (i = 0; i < n; ++i) {
      float s = c_tilde[i];
      for (l = 0; l < n; ++l) s += A[i * n + l] * prev[l];
      cur[i] = s;
    }
  }
  /* h_j = B' v_{j+1} - R_j (u_p + u_r,j - u*): v_N = Q_N e_N, v_k = Q_k e_k + A' v_{k+1}. */
  for (k = N - 1; k >= 0; --k) {
    const float* ck = ws->c + k * n;
    const float* rk = r + k * n;
    const float* q = db->q_diag + (k % qrows) * n;
    for (i = 0; i < n; ++i) {
      const float e = ck[i] - (rk[i] - db->x_nominal[i]);
      float s = q[i] * e;
      if (k < N - 1) {
        for (l = 0; l < n; ++l) s += A[l * n + i] * ws->v[l];
      }
      ws->v_next[i] = s;
    }
    memcpy(ws->v, ws->v_next, (size_t)n * sizeof(float));
    for (j = 0; j < m; ++j) {
      float s = 0.0f;
      float target = u_p != 0 ? u_p[j] : 0.0f;
      for (i = 0; i < n; ++i) s += db->B[i * m + j] * ws->v[i];
      if (track) target += u_ref[k * m + j] - db->u_nominal[j];
      ws->h[k * m + j] = s - db->r_diag[(k % rrows) * m + j] * target;
    }
  }
  /* u0 = -L^-T L^-1 h. */
  for (i = 0; i < nv; ++i) {
    float s = -ws->h[i];
    const float* Li = L + i * nv;
    for (l = 0; l < i; ++l) s -= Li[l] * ws->u0[l];
    ws->u0[i] = s / Li[i];
  }
  for (i = nv - 1; i >= 0; --i) {
    float s = ws->u0[i];
    for (l = i + 1; l < nv; ++l) s -= L[l * nv + i] * ws->u0[l];
    ws->u0[i] = s / L[i * nv + i];
  }
  /* y0 and the bounds: S x_k within [lo, hi] <=> S Bcal u within [lo - S x* - S c, ...]. */
  for (k = 0; k < N; ++k) {
    for (i = 0; i < nb; ++i) {
      const int p = k * nb + i, st = db->bounded_states[i];
      const float shift = db->x_nominal[st] + ws->c[k * n + st];
      const float* row = ws->SB + p * nv;
      float s = 0.0f;
      for (l = 0; l < nv; ++l) s += row[l] * ws->u0[l];
      ws->y0[p] = s;
      ws->lo[p] = db->state_lower[(k % xrows) * nb + i] - shift;
      ws->hi[p] = db->state_upper[(k % xrows) * nb + i] - shift;
    }
  }
  for (j = 0; j < nv; ++j) {
    const int p = ns + j;
    ws->y0[p] = ws->u0[j];
    ws->lo[p] = db->input_lower[(j / m % urows) * m + j % m] - db->u_nominal[j % m];
    ws->hi[p] = db->input_upper[(j / m % urows) * m + j % m] - db->u_nominal[j % m];
  }
}

static int Outside(const epc_workspace* ws, int p, float y) {
  return !(y <= ws->hi[p] + ws->threshold[p]) || !(y >= ws->lo[p] - ws->threshold[p]);
}

/* The KKT test (6.2) of entry `entry`; on a hit, u_best holds its u. */
static int Evaluate(epc_workspace* ws, int entry) {
  const epc_db* db = ws->db;
  const int nv = ws->nv, ns = ws->ns, np = ws->np;
  uint8_t* rows = ws->scratch.q.rows;
  const int k = EntryRows(db, ws->set_offset, entry, rows, db->max_active);
  const float tol2 = db->dependency_tolerance * db->dependency_tolerance;
  float* Wa = ws->scratch.q.Wa;
  float* M = ws->scratch.q.Maa;
  float* s = ws->scratch.q.s;
  float* lam = ws->scratch.q.lam;
  float* w = ws->scratch.q.w;
  float* u = ws->scratch.q.u;
  int i, j, p, l;
  if (k < 0) return 0; /* validated by epc_init: does not happen */
  if (k == 0) {
    for (p = 0; p < np; ++p) {
      if (Outside(ws, p, ws->y0[p])) return 0;
    }
    memcpy(ws->u_best, ws->u0, (size_t)nv * sizeof(float));
    return 1;
  }
  /* s = gamma_a - Gamma_a u0; Wa row i = sign_i W_{p_i}. */
  for (i = 0; i < k; ++i) {
    int pair = 0, upper = 0;
    const float* wp;
    float sg;
    DecodeRow(rows[i], ns, nv, &pair, &upper);
    sg = upper ? 1.0f : -1.0f;
    s[i] = upper ? ws->hi[pair] - ws->y0[pair] : ws->y0[pair] - ws->lo[pair];
    wp = ws->W + pair * nv;
    for (l = 0; l < nv; ++l) Wa[i * nv + l] = sg * wp[l];
  }
  /* M_aa = Wa Wa' (lower triangle) and its Cholesky factor, rejecting dependent rows. */
  for (i = 0; i < k; ++i) {
    for (j = 0; j <= i; ++j) {
      float d = 0.0f;
      const float* a = Wa + i * nv;
      const float* b = Wa + j * nv;
      for (l = 0; l < nv; ++l) d += a[l] * b[l];
      M[i * k + j] = d;
    }
  }
  for (j = 0; j < k; ++j) {
    const float mjj = M[j * k + j];
    float d = mjj, ljj;
    for (p = 0; p < j; ++p) d -= M[j * k + p] * M[j * k + p];
    if (!(d > tol2 * mjj) || !(mjj > 0.0f)) {
      ++ws->info.dependent;
      return 0;
    }
    ljj = sqrtf(d);
    M[j * k + j] = ljj;
    for (i = j + 1; i < k; ++i) {
      float x = M[i * k + j];
      for (p = 0; p < j; ++p) x -= M[i * k + p] * M[j * k + p];
      M[i * k + j] = x / ljj;
    }
  }
  /* lambda_a = -M_aa^-1 s, dual test. */
  for (i = 0; i < k; ++i) {
    float x = -s[i];
    for (p = 0; p < i; ++p) x -= M[i * k + p] * lam[p];
    lam[i] = x / M[i * k + i];
  }
  for (i = k - 1; i >= 0; --i) {
    float x = lam[i];
    for (p = i + 1; p < k; ++p) x -= M[p * k + i] * lam[p];
    lam[i] = x / M[i * k + i];
    if (!(lam[i] >= ws->dual_threshold)) return 0;
  }
  /* w = L^-T Wa' lambda_a = H^-1 Gamma_a' lambda_a; u = u0 - w. */
  for (l = 0; l < nv; ++l) w[l] = 0.0f;
  for (i = 0; i < k; ++i) {
    const float li = lam[i];
    const float* a = Wa + i * nv;
    for (l = 0; l < nv; ++l) w[l] += li * a[l];
  }
  for (i = nv - 1; i >= 0; --i) {
    float x = w[i];
    for (l = i + 1; l < nv; ++l) x -= ws->L[l * nv + i] * w[l];
    w[i] = x / ws->L[i * nv + i];
  }
  /* Primal test: inputs first (cheap), then the state rows y = y0 - S Bcal w. */
  for (l = 0; l < nv; ++l) {
    u[l] = ws->u0[l] - w[l];
    if (Outside(ws, ns + l, u[l])) return 0;
  }
  for (p = 0; p < ns; ++p) {
    const float* row = ws->SB + p * nv;
    float y = ws->y0[p];
    for (l = 0; l < nv; ++l) y -= row[l] * w[l];
    if (Outside(ws, p, y)) return 0;
  }
  memcpy(ws->u_best, u, (size_t)nv * sizeof(float));
  return 1;
}

/* Walks Omega_from (from >= 0) or every entry by index (from = -1; count = |M|), skipping those
 * already seen; stops at a hit or when the budget ends. */
static int Walk(epc_workspace* ws, int from, int count, int* exhausted) {
  const epc_db* db = ws->db;
  const int self = from >= 0 && db->encoding == EPC_ENCODING_RUNS &&
                   ((db->active_set_sizes[from] >> 3) & 1);
  int t;
  for (t = 0; t < count; ++t) {
    const int i = from < 0 ? t
                  : self   ? (t == 0 ? from : Successor(db, ws->succ_offset[from] + t - 1))
                           : Successor(db, ws->succ_offset[from] + t);
    if (ws->seen[i >> 5] & (1u << (i & 31))) continue;
    if (db->max_candidates > 0 && ws->info.candidates >= db->max_candidates) {
      *exhausted = 0;
      return -1;
    }
    ws->seen[i >> 5] |= 1u << (i & 31);
    ++ws->info.candidates;
    if (Evaluate(ws, i)) return i;
  }
  return -1;
}

static void SafeCommand(const epc_workspace* ws, float* u_out) {
  const epc_db* db = ws->db;
  int j;
  for (j = 0; j < db->m; ++j) {
    float u = db->u_nominal[j];
    if (u < db->input_lower[j]) u = db->input_lower[j];
    if (u > db->input_upper[j]) u = db->input_upper[j];
    u_out[j] = u;
  }
}

epc_status epc_query(epc_workspace* ws, const float* x0, const float* r, const float* u_ref,
                     const float* c_tilde, const float* u_p, float* u_out) {
  const epc_db* db;
  int found = -1, exhausted = 1, j, n, m, N;
  const float* law;
  if (ws == 0 || u_out == 0) return EPC_ERR_NULL;
  /* Without an accepted database neither u* nor even m is known: u_out is left as it was. */
  if (!ws->ready || ws->db == 0) return EPC_NOT_READY;
  db = ws->db;
  n = ws->n;
  m = ws->m;
  N = ws->N;
  memset(&ws->info, 0, sizeof ws->info);
  ws->info.index = -1;
  ws->info.previous = ws->previous;
  if (x0 == 0 || r == 0 || c_tilde == 0 || !AllFinite(x0, n) || !AllFinite(r, n * N) ||
      !AllFinite(c_tilde, n) || (u_p != 0 && !AllFinite(u_p, m)) ||
      (u_ref != 0 && db->track_input_reference && !AllFinite(u_ref, m * N))) {
    SafeCommand(ws, u_out);
    return EPC_BAD_INPUT;
  }
  SetOffsets(ws, x0, r, u_ref, c_tilde, u_p);
  memset(ws->seen, 0, sizeof(uint32_t) * (size_t)((ws->K + 31) / 32));
  {
    const int prev = ws->previous;
    int successors = 0, has_successors;
    if (prev >= 0) {
      long bytes;
      int stored;
      EntryLengths(db, prev, &bytes, &stored, &successors);
    }
    has_successors = successors > 0;
    if (has_successors) found = Walk(ws, prev, successors, &exhausted);
    /* The rest by usage: always for `markov`; for `markov_simplified` only within a budget. */
    if (found < 0 && exhausted &&
        (db->ordering == EPC_ORDER_MARKOV || !has_successors || db->max_candidates > 0)) {
      found = Walk(ws, -1, ws->K, &exhausted);
    }
  }
  ws->info.budget_ended = (uint8_t)(found < 0 && !exhausted);
  law = found >= 0 ? ws->u_best : ws->u0;
  for (j = 0; j < m; ++j) {
    float u = db->u_nominal[j] + law[j];
    if (u < db->input_lower[j]) u = db->input_lower[j];
    if (u > db->input_upper[j]) u = db->input_upper[j];
    u_out[j] = u;
  }
  if (!AllFinite(u_out, m)) {
    SafeCommand(ws, u_out);
    return EPC_BAD_INPUT;
  }
  if (found >= 0) {
    ws->previous = found;
    ws->info.index = found;
    return EPC_OK;
  }
  return EPC_SAFETY;
}
