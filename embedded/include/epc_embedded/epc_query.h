/*
 * epc_query.h: the explicit adaptive NMPC database query for microcontrollers (thesis Ch. 6,
 * Alg. 6.2 and Sect. 6.3), in C99 with `float` arithmetic, no heap and no exceptions.
 *
 * Problem. For the affine model (4.1) x_{k+1} - x* = A (x_k - x*) + B (u_k - u*) + c~ with fixed
 * (A, B) and a per-step offset c~ (the learned perturbation, Sect. 6.2.2), the condensed QP (6.1)
 *   min_u 1/2 u'Hu + h'u  s.t.  Gamma u <= gamma,
 *   H = Bcal' Q Bcal + R,  h = Bcal' Q (c - r) - R (u_p + u_r - u*),
 *   Gamma = [S Bcal; -S Bcal; I; -I]
 * is formed each step from (x0, r_1..r_N, u_r, c~, u_p). An entry of the database is an active set
 * a (sorted one-sided rows of Gamma, the row layout of experience_database.hpp); its law (6.3)
 * and multipliers (6.5) are rebuilt through the unconstrained optimum u0 = -H^-1 h:
 *   M_aa lambda_a = -s_a,  M_aa = Gamma_a H^-1 Gamma_a' = W_a' W_a,  s_a = gamma_a - Gamma_a u0,
 *   u = u0 - H^-1 Gamma_a' lambda_a,   W_p = L^-1 G_p' (H = L L', G = [S Bcal; I]),
 * and accepted iff lambda_a >= -eps_d (1 + max_i H_ii) and every row holds within
 * eps_p ||G_p|| (the test (6.2) of KktQuery, with tolerances for single precision).
 * Only H's factor L, the columns W and S Bcal depend on (A, B): they are computed once by
 * epc_init (in double precision) or read from flash when the database was exported with its
 * cached matrices. Per step, everything shared by the candidates (u0, the two-sided constraint
 * values y0 = G u0 and the bounds) is computed once; a candidate costs O(|a|^2 n_v + n_s n_v).
 *
 * Query (Alg. 6.2). The candidates are the successors Omega_{j*} of the previous controller j*
 * (Markov order, simplified to the share rho of its transitions, Sect. 6.1.3), then, when the
 * ordering asks for it, every other entry by decreasing usage (entries are stored in that order,
 * so "by usage" is "by index"). At most `max_candidates` entries are evaluated per step (the
 * evaluation budget: with the per-candidate cost bounded, the worst case is bounded by
 * construction). When no entry passes, the safety controller gives the command: the first input
 * of the unconstrained optimum u0 (the finite-horizon LQR of the same problem, Sect. 6.1.4's
 * "any globally stabilizing controller"), clamped to the input box.
 *
 * Errors. epc_init validates the database (magic, version, sizes against this build's limits,
 * active sets, successor lists, checksum, and optionally the problem fingerprint) and names
 * what is wrong through epc_status_string. epc_query never emits NaN or Inf: a non-finite input
 * or an internal failure yields the safe command u* (clamped to the input box) and a status.
 */
#ifndef EPC_EMBEDDED_EPC_QUERY_H_
#define EPC_EMBEDDED_EPC_QUERY_H_

#include <stdint.h>

/* Sizes of this build's workspace. A generated configuration header (from
 * `epc explicit-export`) may fix them to the exported database; the defaults fit small problems
 * (N <= 16, n <= 12, m <= 4). */
#ifdef EPC_CONFIG_HEADER
#include EPC_CONFIG_HEADER
#endif
#ifndef EPC_MAX_STATES
#define EPC_MAX_STATES 12 /* n */
#endif
#ifndef EPC_MAX_INPUTS
#define EPC_MAX_INPUTS 4 /* m */
#endif
#ifndef EPC_MAX_HORIZON
#define EPC_MAX_HORIZON 16 /* N */
#endif
#ifndef EPC_MAX_BOUNDED_STATES
#define EPC_MAX_BOUNDED_STATES 4 /* |S| */
#endif
#ifndef EPC_MAX_ENTRIES
#define EPC_MAX_ENTRIES 1024 /* |M| */
#endif
#ifndef EPC_MAX_ACTIVE
#define EPC_MAX_ACTIVE (EPC_MAX_INPUTS * EPC_MAX_HORIZON) /* largest |a| */
#endif
/* 1: the database carries L, W and S Bcal in flash, so the workspace holds no copy of them. */
#ifndef EPC_CACHED_MATRICES
#define EPC_CACHED_MATRICES 0
#endif

#define EPC_MAX_VARIABLES (EPC_MAX_INPUTS * EPC_MAX_HORIZON)          /* n_v = m N */
#define EPC_MAX_STATE_ROWS (EPC_MAX_BOUNDED_STATES * EPC_MAX_HORIZON) /* n_s = |S| N */
#define EPC_MAX_PAIRS (EPC_MAX_STATE_ROWS + EPC_MAX_VARIABLES)        /* n_p = n_s + n_v */

#ifdef __cplusplus
extern "C" {
#endif

/** "EPCD": first word of every exported database. */
#define EPC_DB_MAGIC 0x44435045u
/** Layout version of epc_db; a database of another version is refused. */
#define EPC_DB_VERSION 1u

/** Candidate order of Alg. 6.2. */
typedef enum {
  EPC_ORDER_MARKOV = 1,           /**< Omega_{j*}, then every other entry by usage */
  EPC_ORDER_MARKOV_SIMPLIFIED = 2 /**< the simplified Omega_{j*}; the rest only with a budget */
} epc_ordering;

/**
 * How the entries are stored. A run is one constraint of one side over consecutive prediction
 * steps: group g = side (|S| + m) + channel (channel < |S|: bounded state S_channel, else input
 * channel - |S|; side 0 upper, 1 lower) at steps k0 .. k0 + length - 1; the Crazyflie's active
 * sets are one or two runs (a velocity limit or a force bound held over several steps), so runs
 * take a third of the bytes of rows. Runs need |S| + m <= 8 and N <= 16; the exporter otherwise
 * writes rows.
 */
typedef enum {
  EPC_ENCODING_ROWS = 0, /**< one byte per active row, separate size and successor counts */
  EPC_ENCODING_RUNS = 1  /**< one header byte per entry, two bytes per run */
} epc_encoding;

/** Bits of epc_db::constant_rows (weights and bounds that do not vary over the horizon). */
#define EPC_CONSTANT_Q 1u
#define EPC_CONSTANT_R 2u
#define EPC_CONSTANT_STATE_BOUNDS 4u
#define EPC_CONSTANT_INPUT_BOUNDS 8u

/** Outcome of epc_init and epc_query. */
typedef enum {
  EPC_OK = 0,              /**< a database entry gave the command (query) / valid (init) */
  EPC_SAFETY = 1,          /**< no entry passed: the safety controller gave the command */
  EPC_BAD_INPUT = 2,       /**< a non-finite input: the safe command u* was returned */
  EPC_NOT_READY = 3,       /**< no database was accepted by epc_init: u_out left unchanged */
  EPC_ERR_NULL = 10,       /**< a null pointer where a database or workspace is needed */
  EPC_ERR_MAGIC = 11,      /**< not an exported database (wrong magic word) */
  EPC_ERR_VERSION = 12,    /**< exported by another layout version */
  EPC_ERR_SIZES = 13,      /**< sizes inconsistent or beyond this build's EPC_MAX_* limits */
  EPC_ERR_PROBLEM = 14,    /**< the fingerprint is not the expected problem's */
  EPC_ERR_ACTIVE_SET = 15, /**< an active set is not sorted, out of range or two-sided */
  EPC_ERR_SUCCESSORS = 16, /**< a successor index is out of range */
  EPC_ERR_CHECKSUM = 17,   /**< the content does not match its checksum (corrupted) */
  EPC_ERR_DATA = 18,       /**< a weight, bound or matrix entry is not finite or not valid */
  EPC_ERR_HESSIAN = 19,    /**< the condensed Hessian is not positive definite */
  EPC_ERR_CACHE = 20       /**< cached matrices present/absent against EPC_CACHED_MATRICES */
} epc_status;

/** A short description of `status`, naming what was wrong. Never null. */
const char* epc_status_string(epc_status status);

/**
 * The exported database and its problem (const data, meant for flash). Matrices are row-major.
 * Written by `epc explicit-export`; its fields are not meant to be filled by hand.
 */
typedef struct {
  uint32_t magic;                 /**< EPC_DB_MAGIC */
  uint32_t version;               /**< EPC_DB_VERSION */
  uint32_t fingerprint_lo;        /**< low word of the host's problem fingerprint (FNV-1a) */
  uint32_t fingerprint_hi;        /**< high word */
  uint32_t checksum;              /**< FNV-1a over the content (see epc_db_checksum) */
  uint16_t n, m, horizon;         /**< n, m, N */
  uint16_t num_bounded;           /**< |S| */
  uint16_t num_entries;           /**< |M| */
  uint16_t max_active;            /**< largest |a| */
  uint16_t ordering;              /**< epc_ordering */
  uint16_t max_candidates;        /**< evaluation budget per query (0: none) */
  uint16_t track_input_reference; /**< 1: the input cost is about u_r (Sect. 6.1.1) */
  uint16_t successor_index_bytes; /**< 1 or 2 */
  uint16_t encoding;              /**< epc_encoding of the entries */
  /** EPC_CONSTANT_* bits: those per-step arrays hold one row, used at every step. */
  uint16_t constant_rows;
  float primal_tolerance;        /**< eps_p */
  float dual_tolerance;          /**< eps_d */
  float dependency_tolerance;    /**< sine below which active rows count as dependent */
  const float* x_nominal;        /**< x* (n) */
  const float* u_nominal;        /**< u* (m) */
  const float* A;                /**< n x n */
  const float* B;                /**< n x m */
  const float* q_diag;           /**< N x n: diag(Q_1) .. diag(Q_N) (1 x n if EPC_CONSTANT_Q) */
  const float* r_diag;           /**< N x m: diag(R_0) .. diag(R_{N-1}) (1 x m if EPC_CONSTANT_R) */
  const uint8_t* bounded_states; /**< |S| state indices */
  const float* state_lower;      /**< N x |S| (absolute), row k-1 bounds S x_k (one row if
                                      EPC_CONSTANT_STATE_BOUNDS) */
  const float* state_upper;      /**< N x |S| */
  const float* input_lower;      /**< N x m (absolute; one row if EPC_CONSTANT_INPUT_BOUNDS) */
  const float* input_upper;      /**< N x m */
  /** EPC_ENCODING_ROWS: |a_i|. EPC_ENCODING_RUNS: the entry's header byte, bits 0-2 the
   * number of runs of a_i, bit 3 set when Omega_i starts with i itself (the self-loop, not
   * stored), bits 4-7 the number of stored successors. */
  const uint8_t* active_set_sizes;
  /** EPC_ENCODING_ROWS: the rows of a_0, a_1, ... concatenated. EPC_ENCODING_RUNS: their runs,
   * two bytes each: (group << 4 | first step, length - 1), see epc_encoding. */
  const uint8_t* active_rows;
  /** EPC_ENCODING_ROWS: |Omega_i| (after simplification). EPC_ENCODING_RUNS: null. */
  const uint8_t* successor_counts;
  /** The stored successors of Omega_0, Omega_1, ... concatenated, little-endian indices of
   * successor_index_bytes each. */
  const uint8_t* successors;
  /* Cached matrices (null when exported without them). */
  const float* L;   /**< n_v x n_v lower Cholesky factor of H (row-major) */
  const float* W;   /**< n_p x n_v: row p is (L^-1 G_p')' */
  const float* SB;  /**< n_s x n_v: S Bcal */
  float h_diag_max; /**< max_i |H_ii| (with the cached matrices) */
} epc_db;

/** FNV-1a (32 bit) over the database's sizes, tolerances and arrays: what epc_init compares
 * with `checksum`. The exporter computes the same on the float values it writes. */
uint32_t epc_db_checksum(const epc_db* db);

/** What the last query did. */
typedef struct {
  int32_t index;        /**< entry applied, -1 when the safety controller (or u*) ran */
  int32_t previous;     /**< j* the order came from (-1: none) */
  uint16_t candidates;  /**< entries evaluated */
  uint8_t budget_ended; /**< the budget stopped the search before the order ran out */
  uint8_t dependent;    /**< candidates rejected as linearly dependent */
} epc_step_info;

/**
 * Preallocated workspace (model/data split: epc_db is the model, this the data). Sized by the
 * EPC_MAX_* macros; place it in static storage. Its fields are private.
 */
typedef struct {
  const epc_db* db;
  int ready;
  int n, m, N, nb, nv, ns, np, K;
  int previous;
  float dual_threshold;
  uint16_t set_offset[EPC_MAX_ENTRIES + 1];  /* start of a_i in active_rows (bytes) */
  uint16_t succ_offset[EPC_MAX_ENTRIES + 1]; /* start of Omega_i's stored indices */
  uint32_t seen[(EPC_MAX_ENTRIES + 31) / 32];
  const float* L;
  const float* W;
  const float* SB;
#if !EPC_CACHED_MATRICES
  float L_buf[EPC_MAX_VARIABLES * EPC_MAX_VARIABLES];
  float W_buf[EPC_MAX_PAIRS * EPC_MAX_VARIABLES];
  float SB_buf[EPC_MAX_STATE_ROWS * EPC_MAX_VARIABLES];
#endif
  float threshold[EPC_MAX_PAIRS]; /* eps_p ||G_p|| */
  /* Per step. */
  float c[EPC_MAX_STATES * EPC_MAX_HORIZON];
  float v[EPC_MAX_STATES], v_next[EPC_MAX_STATES], e[EPC_MAX_STATES];
  float h[EPC_MAX_VARIABLES], u0[EPC_MAX_VARIABLES];
  float y0[EPC_MAX_PAIRS], lo[EPC_MAX_PAIRS], hi[EPC_MAX_PAIRS];
  /* Per candidate (and, in epc_init, double-precision scratch for the cached matrices). */
  union {
    struct {
      float Wa[EPC_MAX_ACTIVE * EPC_MAX_VARIABLES]; /* row i: sign_i W_{p_i} */
      float Maa[EPC_MAX_ACTIVE * EPC_MAX_ACTIVE];
      float s[EPC_MAX_ACTIVE], lam[EPC_MAX_ACTIVE];
      float w[EPC_MAX_VARIABLES], u[EPC_MAX_VARIABLES];
      uint8_t rows[EPC_MAX_ACTIVE];
    } q;
#if !EPC_CACHED_MATRICES
    struct {
      double H[EPC_MAX_VARIABLES * EPC_MAX_VARIABLES];
      double AkB[EPC_MAX_HORIZON * EPC_MAX_STATES * EPC_MAX_INPUTS];
      double M[EPC_MAX_STATES * EPC_MAX_STATES];
      double T[EPC_MAX_STATES * EPC_MAX_STATES];
      double col[EPC_MAX_VARIABLES];
    } init;
#endif
  } scratch;
  float u_best[EPC_MAX_VARIABLES]; /* u of the last hit (deviation coordinates) */
  epc_step_info info;
} epc_workspace;

/**
 * Validates `db` and prepares `ws` for it: the offsets of the active sets and successor lists,
 * and, without cached matrices, H = Bcal'Q Bcal + R, its factor L, W and S Bcal (in double
 * precision, stored as float). Call once at start-up (not on the control path).
 * @param expected_fingerprint_lo,hi the problem this firmware was built for; both 0 to skip.
 * @returns EPC_OK, or the EPC_ERR_* naming what is wrong (ws is then not ready).
 */
epc_status epc_init(const epc_db* db, uint32_t expected_fingerprint_lo,
                    uint32_t expected_fingerprint_hi, epc_workspace* ws);

/** Forgets the previous controller j* (e.g. after a pause of the loop). */
void epc_reset(epc_workspace* ws);

/**
 * One control step of Alg. 6.2 with the current offset.
 * @param x0 current state (n, absolute)
 * @param r reference r_1..r_N (N x n, row k-1 is r_k, absolute)
 * @param u_ref nominal inputs u_r,0..u_r,N-1 (N x m, absolute), or null (u_r = u*); used only
 *   when the database tracks the input reference
 * @param c_tilde the model's offset c~ (n): the nominal c plus the learned perturbation
 * @param u_p compensating input (m, deviation coordinates), or null for zero
 * @param u_out the command (m, absolute), always finite and inside the input box
 * @returns EPC_OK (an entry's law), EPC_SAFETY (the safety controller), EPC_BAD_INPUT (with u*
 *   as the command) or EPC_NOT_READY (no accepted database: u_out is not written, its size m
 *   being unknown).
 */
epc_status epc_query(epc_workspace* ws, const float* x0, const float* r, const float* u_ref,
                     const float* c_tilde, const float* u_p, float* u_out);

/** What the last epc_query did. */
const epc_step_info* epc_last_step(const epc_workspace* ws);

#ifdef __cplusplus
}
#endif

#endif /* EPC_EMBEDDED_EPC_QUERY_H_ */
