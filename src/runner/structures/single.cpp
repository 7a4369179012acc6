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
  }

  std::vector<ControlLoop*> loops() override { return {&loop_}; }
  void AddColumns(RunLog* log) override { loop_.AddColumns(log); }

  void Step(long, double t, const Eigen::VectorXd& x, const BeliefView& belief, Eigen::VectorXd* u,
            double* row) override {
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
      plant_.linearize(x, loop_.command(), h, &model_);
      loop_.controller().SetAffineModel(model_);
    }
    *u = loop_.Compute().u;
    loop_.Log(row, true);
  }

 private:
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
