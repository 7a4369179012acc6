// `structure: single`: one controller on the plant's own model.
#include "epc/core/linearize.hpp"
#include "structures.hpp"

namespace epc::structures {
namespace {

/// The plant's loop spec with what offline simulation needs: successive linearization and the
/// plant's flat-output map (its tracked outputs are the flat channels).
std::function<ControlLoopSpec(double)> SpecWithFlatOutputs(const PlantSetup& plant) {
  return [&plant](double dt) {
    ControlLoopSpec spec = plant.loop_spec(dt);
    spec.linearize = plant.linearize;
    spec.flat_reference = plant.reference;
    for (std::size_t i = 0; i < plant.tracked.size() && i < 3; ++i) {
      spec.flat_channels.push_back(static_cast<int>(i));
      spec.flat_names.push_back(plant.state_names[static_cast<std::size_t>(plant.tracked[i])]);
    }
    return spec;
  };
}

class SingleLoop final : public LoopStructure {
 public:
  explicit SingleLoop(const StructureContext& c)
      : plant_(c.plant),
        trajectory_(c.trajectory),
        loop_("loop", c.control.Child("loop"), SpecWithFlatOutputs(c.plant), c.plant.input_names) {
    if (loop_.relinearize()) {
      AffineModel probe;
      plant_.linearize(plant_.x_nominal, plant_.u_nominal, loop_.step(), &probe);
      if (!loop_.controller().SetAffineModel(probe)) {
        c.control.Child("loop")
            .Child("relinearize")
            .Fail("controller '" + loop_.type() +
                  "' keeps a fixed model (successive linearization needs epc, linear_mpc or lqr)");
      }
    }
    // The loop drives the plant directly, so the runner's step is its period.
    loop_.PrepareOutput(loop_.period(), c.plant.u_nominal);
  }

  std::vector<ControlLoop*> loops() override { return {&loop_}; }
  void AddColumns(RunLog* log) override { loop_.AddColumns(log); }

  void Step(long k, double t, const Eigen::VectorXd& x, const BeliefView& belief,
            Eigen::VectorXd* u, double* row) override {
    const bool runs = loop_.StartStep(k, true);
    if (runs) Compute(t, x, belief, k);
    *u = loop_.held();
    loop_.Log(row, runs);
  }

  bool InStepArrival(long k, double* after_s, Eigen::VectorXd* u_after) const override {
    const Eigen::VectorXd* arriving = nullptr;
    if (!loop_.ArrivesWithin(k, after_s, &arriving)) return false;
    *u_after = *arriving;
    return true;
  }

 private:
  void Compute(double t, const Eigen::VectorXd& x, const BeliefView& belief, long k) {
    ControllerInput& in = loop_.input();
    in.x = x;
    SetLoopBelief(belief, 0, static_cast<int>(x.size()), &in);
    in.time = t;
    const double h = loop_.step();
    for (Eigen::Index j = 0; j < in.reference.cols(); ++j) {
      plant_.reference(trajectory_.Evaluate(t + static_cast<double>(j + 1) * h),
                       in.reference.col(j), in.reference_input.col(j));
    }
    if (loop_.relinearize()) {
      // About the command the plant is receiving: the last one computed, or under a compute
      // delay the one in force.
      const Eigen::VectorXd& u_lin = loop_.compute_delay() ? loop_.held() : loop_.command();
      plant_.linearize(x, u_lin, h, &model_);
      loop_.controller().SetAffineModel(model_);
    }
    loop_.Send(k, loop_.Compute().u);
  }

  const PlantSetup& plant_;
  const Trajectory& trajectory_;
  ControlLoop loop_;
  AffineModel model_;
};

}  // namespace

void RegisterSingle(StructureRegistry& registry) {
  registry.Register("single", "one controller on the plant's own model (control.loop)",
                    [](const StructureContext& c) { return std::make_unique<SingleLoop>(c); });
}

}  // namespace epc::structures
