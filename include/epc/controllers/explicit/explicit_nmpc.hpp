#pragma once
/// @file
/// Explicit adaptive NMPC: the online database query of Alg. 6.2 (Sect. 6.1.4).
///
/// Each step the condensed QP (6.1) of the current affine model (4.1) is formed as in EPC
/// (CondensedQpBuilder), and the stored active sets are tested in a fixed order with the
/// parameterized KKT test (6.2)-(6.5) (KktQuery); the first that passes gives the command
/// @f$ u^* + u_0 @f$. The order is chosen by `ordering`:
///  - `markov`: @f$ \Omega_{j^*} @f$, the successors of the previous controller @f$ j^* @f$ by
///    decreasing transition probability, then every other entry by decreasing usage;
///  - `markov_simplified`: the successors covering `rho` of @f$ j^* @f$'s transitions
///    (Sect. 6.1.3), then the other entries by usage only while a budget is configured and
///    lasts (so a transition the simplified list dropped is still found when time allows);
///    with no previous controller, or one without recorded successors, every entry by usage;
///  - `simple`: EPC's importance order (most recently used first, Sect. 3.1.2), no Markov chain;
///    the previous controller is thus always tried first, as the Markov order's self-loop is;
///  - `usage`: the order "based on measures of controller utility" Sect. 6.1.4 compares with:
///    every entry by its importance score from the build (how often Alg. 6.1 entered it,
///    ExplicitDatabase::usage_order), fixed during the flight; no previous-first rule, so the
///    previous controller costs its rank in that order.
/// A per-step budget (`max_candidates`, `max_query_us`; 0 = none) ends the search early; when it
/// ends without a hit the **safety controller** computes the command (a short-horizon
/// soft-constrained MPC by default, or any controller the registry builds; Sect. 6.1.4). The
/// previous controller stays @f$ j^* @f$ until another entry is found.
///
/// Adaptation (Sect. 6.2.2). The laws are parameterized by (A, B, c~): `SetOffset(c~, u_p)` keeps
/// the precomputed laws (fixed A, B: a hit is a few small products), `SetModel` with a new (A, B)
/// (successive linearization, as for the pendulum) makes the query use the per-step setup path.
/// The safety controller receives the same model. `SetStepOffsets(C~, U_p)` gives one offset per
/// horizon step as Epc::SetStepOffsets does (the laws stay valid: the offsets enter only h and
/// gamma of (6.1)); the safety controller, which takes one affine model through the Controller
/// interface, then receives the first step's offset c~_0 and u_p,0.
///
/// Real-time properties: no allocation on a hit with fixed (A, B) beyond the safety controller's
/// own; the command is clamped to the input box and never NaN (the Controller base's fallback).

#include <memory>
#include <string>
#include <vector>

#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/epc/kkt_query.hpp"
#include "epc/controllers/explicit/explicit_database.hpp"
#include "epc/mpc/condensed_qp.hpp"

namespace epc {

/// The candidate order of Alg. 6.2.
enum class ExplicitOrdering { kSimple, kMarkov, kMarkovSimplified, kUsage };

/// "simple", "markov", "markov_simplified" or "usage".
const char* ToString(ExplicitOrdering ordering);
/// @throws std::invalid_argument listing the names for an unknown one.
ExplicitOrdering ParseExplicitOrdering(const std::string& name);

/// Tunables of ExplicitNmpc.
struct ExplicitNmpcSettings {
  ExplicitOrdering ordering = ExplicitOrdering::kMarkovSimplified;
  /// Share of each controller's transitions its simplified successor list covers, (0, 1].
  double rho = 0.99;
  /// Candidates evaluated per step at most (0: no limit).
  int max_candidates = 0;
  /// Query time per step at most, microseconds (0: no limit); checked before each candidate.
  double max_query_us = 0.0;
  /// Tolerances of the KKT test.
  KktQuerySettings kkt;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// What the last Compute did.
struct ExplicitStepInfo {
  int candidates = 0;         ///< entries evaluated
  int hit = -1;               ///< entry applied, -1 when the safety controller ran
  int previous = -1;          ///< j* the order was taken from
  bool budget_ended = false;  ///< the budget stopped the search before the order was exhausted
  double query_us = 0.0;      ///< time of the database search alone
};

/// Running totals over every Compute.
struct ExplicitTotals {
  long queries = 0;
  long hits = 0;
  long safety_calls = 0;
  long candidates = 0;
  long budget_ended = 0;
  double query_us = 0.0;  ///< summed search time
};

/// Storage a database needs at run time (Table 6.6): active sets as row indices and the
/// successor lists of the configured ordering, each with a one-byte length, indices in one byte
/// when they fit (fewer than 256 rows or entries) and two otherwise; the cached laws
/// (M_aa^-1 and R of every entry, experience_database.hpp) in single precision.
struct ExplicitFootprint {
  int entries = 0;
  double successors_mean = 0.0;  ///< successors evaluated before "the rest", per entry
  long active_set_bytes = 0;
  long successor_bytes = 0;
  long law_cache_bytes = 0;
  long bytes() const { return active_set_bytes + successor_bytes; }
  long bytes_with_cache() const { return bytes() + law_cache_bytes; }
};

class ExplicitNmpc final : public Controller {
 public:
  /// @param setup the problem and nominal model (as for Epc); its model name, problem and model
  ///   must match the database's signature.
  /// @param safety the safety controller (same sizes; horizon <= N); must not be null.
  /// @throws std::invalid_argument naming the mismatch or the invalid setting.
  ExplicitNmpc(EpcSetup setup, ExplicitDatabase database, std::unique_ptr<Controller> safety,
               ExplicitNmpcSettings settings = {});

  /// New affine model; a new (A, B) makes the laws stale (setup path). Passed to the safety
  /// controller. @throws std::invalid_argument on a size mismatch or a non-finite entry.
  void SetModel(const AffineModel& model);
  /// New offset c~ and compensating input u_p (empty for zero); keeps the precomputed laws.
  /// Equivalent to SetStepOffsets with every column equal.
  void SetOffset(const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p);
  /// New offsets per horizon step, as Epc::SetStepOffsets: `c_tilde` n x N (column j the offset
  /// of x_{j+1} = A x_j + B u_j + c~_j), `u_p` m x N or empty for zero; keeps the precomputed
  /// laws. The safety controller receives column 0 of each (see the file comment).
  /// @throws std::invalid_argument naming `c_tilde` or `u_p` on a wrong size or a non-finite
  ///   entry (nothing is changed then).
  void SetStepOffsets(const Eigen::MatrixXd& c_tilde, const Eigen::MatrixXd& u_p);

  const ExplicitDatabase& database() const { return database_; }
  const ExplicitStepInfo& last_step() const { return info_; }
  const ExplicitTotals& totals() const { return totals_; }
  const ExplicitNmpcSettings& settings() const { return settings_; }
  const EpcSetup& setup() const { return setup_; }
  const Controller& safety() const { return *safety_; }
  /// The candidate list of entry j under the configured ordering (before "the rest").
  const std::vector<int>& successors(int j) const { return omega_[j]; }
  /// What the database takes at run time under the configured ordering.
  ExplicitFootprint Footprint() const;
  /// The full input sequence (deviation coordinates) of the last hit.
  const Eigen::VectorXd& last_solution() const { return query_.solution(); }

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  bool DoSetAffineModel(const AffineModel& model) override {
    SetModel(model);
    return true;
  }
  bool Try(int entry);  // evaluates one candidate, counting it
  bool BudgetLeft(double start_us) const;

  EpcSetup setup_;
  ExplicitDatabase database_;
  std::unique_ptr<Controller> safety_;
  ExplicitNmpcSettings settings_;
  AffineModel model_;
  bool structure_dirty_ = false;
  long laws_version_ = -1;

  CondensedQpBuilder builder_;
  MpcStepData data_;
  CondensedQp qp_;
  KktQuery query_;
  std::vector<ExperienceElement> elements_;
  std::vector<std::vector<int>> omega_;  // per entry, the ordered successors
  std::vector<int> usage_order_;
  std::vector<int> recent_;  // simple ordering: most recently used first
  std::vector<long> seen_;   // stamp per entry: evaluated this step
  long stamp_ = 0;
  int previous_ = -1;
  ControllerInput safety_input_;
  ExplicitStepInfo info_;
  ExplicitTotals totals_;
};

}  // namespace epc
