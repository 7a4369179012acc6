// The microcontroller runtime (embedded/src/epc_query.c) on the host: its law reconstruction and
// KKT test on a problem solved by hand, the Markov walk and its budget, and the refusal of bad
// databases and inputs (Alg. 6.2, Sect. 6.3). The replay against the C++ query on the Crazyflie
// database is the embedded.Replay_* tests (embedded/scripts/replay.sh).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "epc_embedded/epc_query.h"

namespace {

/// x+ = x + u + c~ (n = m = N = 1, x* = u* = 0), Q = R = 1, |u| <= 1, no state bounds:
/// H = 2, h = c - r with c = x0 + c~, so u0 = (r - x0 - c~) / 2. Entries: 0 = {} (unconstrained),
/// 1 = {u upper} (row 0), 2 = {u lower} (row 1). The optimum is u = clamp(u0, -1, 1).
struct TinyDb {
  float x_nominal[1] = {0.0f}, u_nominal[1] = {0.0f}, A[1] = {1.0f}, B[1] = {1.0f};
  float q[1] = {1.0f}, r[1] = {1.0f}, u_lo[1] = {-1.0f}, u_hi[1] = {1.0f};
  std::vector<uint8_t> sizes{0, 1, 1}, rows{0, 1}, succ_counts{3, 1, 1}, succ{0, 1, 2, 1, 2};
  epc_db db{};

  TinyDb() {
    db.magic = EPC_DB_MAGIC;
    db.version = EPC_DB_VERSION;
    db.fingerprint_lo = 0x1234u;
    db.fingerprint_hi = 0x5678u;
    db.n = db.m = db.horizon = 1;
    db.num_bounded = 0;
    db.num_entries = 3;
    db.max_active = 1;
    db.ordering = EPC_ORDER_MARKOV_SIMPLIFIED;
    db.max_candidates = 0;
    db.track_input_reference = 0;
    db.successor_index_bytes = 1;
    db.primal_tolerance = 1e-5f;
    db.dual_tolerance = 1e-5f;
    db.dependency_tolerance = 1e-3f;
    db.x_nominal = x_nominal;
    db.u_nominal = u_nominal;
    db.A = A;
    db.B = B;
    db.q_diag = q;
    db.r_diag = r;
    db.input_lower = u_lo;
    db.input_upper = u_hi;
    Point();
  }
  /// Re-points the arrays (after a vector changed) and recomputes the checksum.
  void Point() {
    db.active_set_sizes = sizes.data();
    db.active_rows = rows.data();
    db.successor_counts = succ_counts.data();
    db.successors = succ.data();
    db.checksum = epc_db_checksum(&db);
  }
};

struct Runtime {
  std::unique_ptr<epc_workspace> ws = std::make_unique<epc_workspace>();
  epc_status Init(const epc_db& db) { return epc_init(&db, 0x1234u, 0x5678u, ws.get()); }
  epc_status Query(float x0, float ref, float c = 0.0f, float* u = nullptr) {
    float out = 0.0f;
    const epc_status s = epc_query(ws.get(), &x0, &ref, nullptr, &c, nullptr, &out);
    if (u != nullptr) *u = out;
    return s;
  }
};

TEST(EpcQueryRuntime, ReconstructsTheOptimalLawOfEachActiveSet) {
  TinyDb t;
  Runtime rt;
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  float u = 0.0f;
  // Inside the box: the unconstrained entry, u = (r - x0 - c~) / 2.
  EXPECT_EQ(rt.Query(0.2f, 1.0f, 0.1f, &u), EPC_OK);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 0);
  EXPECT_NEAR(u, (1.0f - 0.2f - 0.1f) / 2.0f, 1e-6f);
  // Beyond the upper bound: entry 1 (its multiplier is positive), u = 1.
  EXPECT_EQ(rt.Query(0.0f, 4.0f, 0.0f, &u), EPC_OK);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 1);
  EXPECT_EQ(epc_last_step(rt.ws.get())->previous, 0);
  EXPECT_NEAR(u, 1.0f, 1e-6f);
  // The offset c~ moves the law (adaptation): the same state and reference, now below -1
  // (after a reset, so that every entry is a candidate).
  epc_reset(rt.ws.get());
  EXPECT_EQ(rt.Query(0.0f, 1.0f, 5.0f, &u), EPC_OK);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 2);
  EXPECT_NEAR(u, -1.0f, 1e-6f);
}

TEST(EpcQueryRuntime, RunsEncodingDecodesToTheSameEntries) {
  // The same database with its entries as runs: entry 1 = group 0 (input upper) at step 0,
  // entry 2 = group 1 (input lower); every list starts with its own entry (the self-loop bit).
  TinyDb t;
  t.db.encoding = EPC_ENCODING_RUNS;
  t.sizes = {0 | 8 | 2 << 4, 1 | 8, 1 | 8};
  t.rows = {0x00, 0, 0x10, 0};
  t.succ = {1, 2};
  t.Point();
  Runtime rt;
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  float u = 0.0f;
  EXPECT_EQ(rt.Query(0.0f, 4.0f, 0.0f, &u), EPC_OK);  // by usage: 0 misses, 1 hits
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 1);
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 2);
  EXPECT_NEAR(u, 1.0f, 1e-6f);
  EXPECT_EQ(rt.Query(0.0f, 3.0f, 0.0f, &u), EPC_OK);  // Omega_1 = {1}: the self-loop
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 1);
  epc_reset(rt.ws.get());
  EXPECT_EQ(rt.Query(0.0f, -4.0f, 0.0f, &u), EPC_OK);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 2);
  EXPECT_NEAR(u, -1.0f, 1e-6f);
  EXPECT_EQ(rt.Query(0.0f, 0.5f, 0.0f, &u), EPC_SAFETY);  // Omega_2 = {2} only
  // A run past the horizon is refused.
  t.rows = {0x01, 0, 0x10, 0};
  t.Point();
  EXPECT_EQ(rt.Init(t.db), EPC_ERR_ACTIVE_SET);
}

TEST(EpcQueryRuntime, WalksTheSuccessorsOfThePreviousControllerFirst) {
  TinyDb t;
  Runtime rt;
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  ASSERT_EQ(rt.Query(0.0f, 4.0f), EPC_OK);  // no previous: by usage, 0 then 1
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 2);
  ASSERT_EQ(rt.Query(0.0f, 3.0f), EPC_OK);  // Omega_1 = {1}: one candidate
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 1);
  // markov_simplified without a budget: Omega_1 = {1} misses, the rest is not searched.
  float u = 0.0f;
  EXPECT_EQ(rt.Query(0.0f, 0.5f, 0.0f, &u), EPC_SAFETY);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, -1);
  EXPECT_NEAR(u, 0.25f, 1e-6f);  // the safety controller: the unconstrained optimum
  // A budget lets the search continue past the simplified list.
  t.db.max_candidates = 8;
  t.Point();
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  ASSERT_EQ(rt.Query(0.0f, 4.0f), EPC_OK);
  EXPECT_EQ(rt.Query(0.0f, 0.5f, 0.0f, &u), EPC_OK);
  EXPECT_EQ(epc_last_step(rt.ws.get())->index, 0);
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 2);
}

TEST(EpcQueryRuntime, TheBudgetEndsTheSearchWithTheSafetyCommand) {
  TinyDb t;
  t.db.max_candidates = 1;
  t.Point();
  Runtime rt;
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  ASSERT_EQ(rt.Query(0.0f, 0.5f), EPC_OK);  // entry 0, the first by usage
  float u = 0.0f;
  EXPECT_EQ(rt.Query(0.0f, 4.0f, 0.0f, &u), EPC_SAFETY);  // Omega_0 starts with 0: a miss
  EXPECT_EQ(epc_last_step(rt.ws.get())->candidates, 1);
  EXPECT_EQ(epc_last_step(rt.ws.get())->budget_ended, 1);
  EXPECT_FLOAT_EQ(u, 1.0f);  // u0 = 2 clamped to the box
}

TEST(EpcQueryRuntime, NonFiniteInputsGiveTheSafeCommand) {
  TinyDb t;
  t.u_nominal[0] = 0.3f;
  t.Point();
  Runtime rt;
  ASSERT_EQ(rt.Init(t.db), EPC_OK);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  float u = 0.0f;
  EXPECT_EQ(rt.Query(nan, 1.0f, 0.0f, &u), EPC_BAD_INPUT);
  EXPECT_FLOAT_EQ(u, 0.3f);
  EXPECT_EQ(rt.Query(0.0f, inf, 0.0f, &u), EPC_BAD_INPUT);
  EXPECT_FLOAT_EQ(u, 0.3f);
  EXPECT_EQ(rt.Query(0.0f, 1.0f, nan, &u), EPC_BAD_INPUT);
  EXPECT_FLOAT_EQ(u, 0.3f);
  // Huge but finite inputs overflow inside: still a finite command inside the box.
  EXPECT_NE(rt.Query(3e38f, -3e38f, 3e38f, &u), EPC_OK);
  EXPECT_TRUE(std::isfinite(u));
  EXPECT_GE(u, -1.0f);
  EXPECT_LE(u, 1.0f);
  Runtime fresh;
  EXPECT_EQ(fresh.Query(0.0f, 1.0f, 0.0f, &u), EPC_NOT_READY);
  EXPECT_TRUE(std::isfinite(u));
}

TEST(EpcQueryRuntime, RefusesBadDatabasesNamingTheProblem) {
  Runtime rt;
  EXPECT_EQ(epc_init(nullptr, 0, 0, rt.ws.get()), EPC_ERR_NULL);
  {
    TinyDb t;
    t.db.magic = 0;
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_MAGIC);
  }
  {
    TinyDb t;
    t.db.version = EPC_DB_VERSION + 1;
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_VERSION);
  }
  {
    TinyDb t;  // another problem
    EXPECT_EQ(epc_init(&t.db, 0x1234u, 0x9999u, rt.ws.get()), EPC_ERR_PROBLEM);
    EXPECT_EQ(epc_init(&t.db, 0, 0, rt.ws.get()), EPC_OK);  // no expectation: accepted
  }
  {
    TinyDb t;  // a corrupted byte
    t.rows[1] = 0;
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_CHECKSUM);
  }
  {
    TinyDb t;  // beyond this build's limits
    t.db.horizon = EPC_MAX_HORIZON + 1;
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_SIZES);
  }
  {
    TinyDb t;  // more active rows than variables
    t.sizes = {0, 2, 1};
    t.rows = {0, 1, 1};
    t.db.max_active = 2;
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_SIZES);
  }
  {
    TinyDb t;  // an active set larger than the declared largest
    t.sizes = {0, 1, 1};
    t.db.max_active = 0;
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_ACTIVE_SET);
  }
  {
    TinyDb t;  // a row beyond the layout
    t.rows = {0, 7};
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_ACTIVE_SET);
  }
  {
    TinyDb t;
    t.succ = {0, 1, 3, 1, 2};
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_SUCCESSORS);
  }
  {
    TinyDb t;
    t.r[0] = -1.0f;
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_DATA);
  }
  {
    TinyDb t;
    t.q[0] = 0.0f;
    t.r[0] = 0.0f;
    t.Point();
    EXPECT_EQ(rt.Init(t.db), EPC_ERR_DATA);  // R must be positive definite
  }
  // After a refusal the workspace is not ready: the query returns the safe command.
  float u = 0.0f;
  EXPECT_EQ(rt.Query(0.0f, 1.0f, 0.0f, &u), EPC_NOT_READY);
  EXPECT_TRUE(std::isfinite(u));
  for (int s : {EPC_OK, EPC_SAFETY, EPC_ERR_CHECKSUM, EPC_ERR_CACHE}) {
    EXPECT_STRNE(epc_status_string(static_cast<epc_status>(s)), "unknown status");
  }
}

}  // namespace
