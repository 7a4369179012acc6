#include "epc/runner/user_problem.hpp"

#include <limits>

namespace epc {

bool IsUserProblem(const ConfigNode& root) { return root.IsMap() && root.Has("problem"); }

UserProblem ParseUserProblem(const ConfigNode& root) {
  UserProblem up{ControlLoopSpec{}, root, Eigen::VectorXd(), Eigen::VectorXd(), 2.0, 1};
  for (const std::string& key : root.Keys()) {
    if (key != "problem" && key != "settings") {
      root.Child(key).Fail("a problem file has only 'problem' and 'settings' blocks");
    }
  }
  if (!root.Has("settings")) root.Fail("a problem file needs a settings: {...} block");
  const ConfigNode p = root.Child("problem");
  ControlLoopSpec& spec = up.spec;
  spec.model_name = p.Get<std::string>("name");
  if (spec.model_name.empty()) p.Child("name").Fail("expected a non-empty model name");
  spec.dt = p.GetNumberIn("dt", NumberRange{0.0, 3600.0, false, true, "s"});
  spec.period = spec.dt;
  const ConfigNode A = p.Child("A");
  if (!A.IsSequence() || A.size() < 1) A.Fail("expected the (n, n) matrix as a list of rows");
  const int n = static_cast<int>(A.size());
  spec.model.A = A.AsMatrix(n, n);
  const ConfigNode B = p.Child("B");
  if (!B.IsSequence() || B.size() != A.size() || !B.Element(0).IsSequence()) {
    B.Fail("expected the (n, m) matrix as a list of " + std::to_string(n) + " rows");
  }
  const int m = static_cast<int>(B.Element(0).size());
  if (m < 1) B.Fail("expected at least one input column");
  spec.model.B = B.AsMatrix(n, m);
  if (!spec.model.A.allFinite()) A.Fail("expected finite entries");
  if (!spec.model.B.allFinite()) B.Fail("expected finite entries");
  const auto vector_or = [&p](const char* key, int size, double fallback) {
    const Eigen::VectorXd v =
        p.Has(key) ? p.GetVector(key, size) : Eigen::VectorXd::Constant(size, fallback);
    return v;
  };
  spec.model.c = vector_or("c", n, 0.0);
  spec.x_nominal = vector_or("x_nominal", n, 0.0);
  spec.u_nominal = vector_or("u_nominal", m, 0.0);
  for (const char* key : {"c", "x_nominal", "u_nominal"}) {
    if (p.Has(key) && !p.GetVector(key).allFinite()) p.Child(key).Fail("expected finite entries");
  }
  const double inf = std::numeric_limits<double>::infinity();
  spec.input_lower = vector_or("u_lower", m, -inf);
  spec.input_upper = vector_or("u_upper", m, inf);
  if (!(spec.input_lower.array() <= spec.input_upper.array()).all()) {
    p.Child("u_upper").Fail("expected every entry >= the one of u_lower");
  }
  const ConfigNode settings = root.Child("settings");
  const bool has_build = settings.Has("build");
  if (p.Has("replay")) {
    const ConfigNode r = p.Child("replay");
    up.replay_lower = r.GetVector("lower", n);
    up.replay_upper = r.GetVector("upper", n);
    up.replay_hold_s = r.GetNumberIn("hold_s", 2.0, NumberRange{0.0, 3600.0, false, true, "s"});
    const long seed = r.Get<long>("seed", 1);
    if (seed < 0) r.Child("seed").Fail("expected a seed >= 0");
    up.replay_seed = static_cast<std::uint64_t>(seed);
    if (!up.replay_lower.allFinite() || !up.replay_upper.allFinite() ||
        !(up.replay_lower.array() <= up.replay_upper.array()).all()) {
      r.Fail("expected finite lower <= upper");
    }
  } else if (has_build && settings.Child("build").Has("sample_lower") &&
             settings.Child("build").Has("sample_upper")) {
    up.replay_lower = settings.Child("build").GetVector("sample_lower", n);
    up.replay_upper = settings.Child("build").GetVector("sample_upper", n);
  }
  return up;
}

std::unique_ptr<Controller> MakeUserProblemController(const UserProblem& problem) {
  return ControllerRegistry::Instance().Create("explicit_nmpc", problem.spec, problem.settings());
}

}  // namespace epc
