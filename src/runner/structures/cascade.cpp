// `structure: cascade`: the quadrotor's outer translational loop and inner attitude loop ([81]).
#include "epc/sim/cascade.hpp"

#include <cmath>

#include "../plants/model_setup.hpp"
#include "epc/models/rotations.hpp"
#include "epc/traj/flat_outputs.hpp"
#include "structures.hpp"

namespace epc::structures {
namespace {

const QuadrotorParameters& Parameters(const StructureContext& c) {
  const auto* p = std::any_cast<QuadrotorParameters>(&c.plant.parameters);
  if (p == nullptr) {
    const std::string msg = "the cascade structure needs the quadrotor plant, got '" +
                            c.plant.type + "' (use structure: single)";
    if (c.control.Has("structure")) c.control.Child("structure").Fail(msg);
    c.control.Fail(msg);
  }
  return *p;
}

class Cascade final : public LoopStructure {
 public:
  explicit Cascade(const StructureContext& c)
      : params_(Parameters(c)),
        trajectory_(c.trajectory),
        outer_("outer", c.control.Child("outer"), OuterSpec(params_), {"fx", "fy", "fz"}),
        inner_("inner", c.control.Child("inner"), InnerSpec(params_), {"tau_x", "tau_y", "tau_z"}),
        max_tilt_(c.control.Get<double>("max_tilt_rad", 0.8)) {
    inner_.set_state_offset(6);  // [p; v] then [attitude; rates] in the 12-state plant
    const double ratio = inner_.rate_hz() / outer_.rate_hz();
    ratio_ = static_cast<int>(std::lround(ratio));
    if (ratio_ < 1 || std::abs(ratio_ * outer_.rate_hz() - inner_.rate_hz()) > 1e-9) {
      c.control.Child("inner").Child("rate_hz").Fail(
          "the inner rate must be a whole multiple of the outer rate");
    }
    if (!(max_tilt_ > 0.0 && max_tilt_ <= 1.5707963267948966)) {
      c.control.Child("max_tilt_rad").Fail("expected a tilt in (0, pi/2]");
    }
    for (ControlLoop* l : loops()) {
      if (l->relinearize()) {
        c.control.Child(l->name())
            .Child("relinearize")
            .Fail(
                "the cascade's sub-models are linear about hover; relinearize needs structure: "
                "single");
      }
    }
    setpoint_ = AttitudeSetpoint{params_.HoverThrust(), Eigen::Vector3d::Zero()};
    att_ref_.setZero();
    // The outer loop sends its attitude setpoint (thrust, roll, pitch, yaw) to the inner loop,
    // which drives the plant: the runner's step is the inner period.
    sent_.resize(4);
    Pack(setpoint_, &sent_);
    outer_.PrepareOutput(inner_.period(), sent_);
    inner_.PrepareOutput(inner_.period(), Eigen::VectorXd::Zero(3));
  }

  std::vector<ControlLoop*> loops() override { return {&outer_, &inner_}; }

  void AddColumns(RunLog* log) override {
    outer_.AddColumns(log);
    inner_.AddColumns(log);
    setpoint_column_ = log->AddColumns({"roll_setpoint", "pitch_setpoint"});
  }

  void Step(long k, double t, const Eigen::VectorXd& xc, const BeliefView& belief,
            Eigen::VectorXd* u, double* row) override {
    const Quadrotor::State x = xc;
    const bool outer_runs = outer_.StartStep(k, k % ratio_ == 0);
    if (outer_runs) {
      ControllerInput& in = outer_.input();
      in.x = ProjectToTranslation(x);
      SetLoopBelief(belief, 0, 6, &in);
      in.time = t;
      const double h = outer_.step();
      for (Eigen::Index j = 0; j < in.reference.cols(); ++j) {
        const FlatState fr = trajectory_.Evaluate(t + static_cast<double>(j + 1) * h);
        in.reference.col(j) << fr.position, fr.velocity;
        // The flatness force f = m (a + g e3) (Sect. 6.1.1's nominal input u_r).
        in.reference_input.col(j) =
            params_.mass * (fr.acceleration + Eigen::Vector3d(0.0, 0.0, params_.gravity));
      }
      // The force the last setpoint gave the plant (thrust and tilt clamped): what the outer
      // loop's command became, for a learner's sample (Sect. 4.1.1).
      const Eigen::Vector3d& a = setpoint_.attitude;
      in.applied_input = setpoint_.thrust * RotationZyx(a(0), a(1), a(2)).col(2);
      const Eigen::Vector3d force = outer_.Compute().u;
      Pack(ForceToAttitude(force, trajectory_.Evaluate(t).yaw, params_, max_tilt_), &sent_);
      outer_.Send(k, sent_);
    }
    Unpack(outer_.held(), &setpoint_);
    const bool inner_runs = inner_.StartStep(k, true);
    if (inner_runs) ComputeInner(k, t, x, belief);
    (*u)(0) = setpoint_.thrust;
    u->tail<3>() = inner_.held();
    outer_.Log(row, outer_runs);
    inner_.Log(row, inner_runs);
    row[setpoint_column_] = setpoint_.attitude(0);
    row[setpoint_column_ + 1] = setpoint_.attitude(1);
  }

  bool InStepArrival(long k, double* after_s, Eigen::VectorXd* u_after) const override {
    const Eigen::VectorXd* torques = nullptr;
    if (!inner_.ArrivesWithin(k, after_s, &torques)) return false;
    (*u_after)(0) = setpoint_.thrust;
    u_after->tail<3>() = *torques;
    return true;
  }

 private:
  static void Pack(const AttitudeSetpoint& s, Eigen::VectorXd* v) {
    (*v)(0) = s.thrust;
    v->tail<3>() = s.attitude;
  }
  static void Unpack(const Eigen::VectorXd& v, AttitudeSetpoint* s) {
    s->thrust = v(0);
    s->attitude = v.tail<3>();
  }

  void ComputeInner(long k, double t, const Quadrotor::State& x, const BeliefView& belief) {
    ControllerInput& in = inner_.input();
    in.x = ProjectToAttitude(x);
    in.context = x.head<3>();  // the position, for learners that condition on it
    SetLoopBelief(belief, 6, 6, &in);
    in.time = t;
    att_ref_.head<3>() = setpoint_.attitude;
    in.reference.colwise() = att_ref_;
    inner_.Send(k, inner_.Compute().u);
  }

  static std::function<ControlLoopSpec(double)> OuterSpec(const QuadrotorParameters& p) {
    return [p](double dt) {
      const QuadrotorTranslation model(p);
      const Eigen::Vector3d hi(0.5 * p.thrust_max, 0.5 * p.thrust_max, p.thrust_max);
      const Eigen::Vector3d lo(-0.5 * p.thrust_max, -0.5 * p.thrust_max, p.thrust_min);
      ControlLoopSpec spec =
          ModelLoopSpec(model, QuadrotorTranslation::State::Zero(), model.HoverInput(), dt, lo, hi);
      // Flat outputs: the position; u_r is the flatness force f = m (a + g e3).
      spec.flat_reference = [p](const FlatState& f, Eigen::Ref<Eigen::VectorXd> x,
                                Eigen::Ref<Eigen::VectorXd> u) {
        x << f.position, f.velocity;
        u = p.mass * (f.acceleration + Eigen::Vector3d(0.0, 0.0, p.gravity));
      };
      spec.flat_channels = {0, 1, 2};
      spec.flat_names = {"px", "py", "pz"};
      return spec;
    };
  }
  static std::function<ControlLoopSpec(double)> InnerSpec(const QuadrotorParameters& p) {
    return [p](double dt) {
      ControlLoopSpec spec =
          ModelLoopSpec(QuadrotorAttitude(p), QuadrotorAttitude::State::Zero(),
                        QuadrotorAttitude::Input::Zero(), dt, -p.torque_max, p.torque_max);
      spec.context_names = {"x", "y", "z"};
      // Flat outputs: roll, pitch and yaw in the position channels (offline simulation of the
      // attitude loop alone, Sect. 6.2.2).
      spec.flat_reference = [p](const FlatState& f, Eigen::Ref<Eigen::VectorXd> x,
                                Eigen::Ref<Eigen::VectorXd> u) {
        const AttitudeReference r = FlatToAttitude(f, p);
        x = r.state;
        u = r.input;
      };
      spec.flat_channels = {0, 1, 2};
      spec.flat_names = {"roll", "pitch", "yaw"};
      spec.reference_hold = true;  // Step: the outer loop's attitude, zero rates, over the window
      return spec;
    };
  }

  QuadrotorParameters params_;
  const Trajectory& trajectory_;
  ControlLoop outer_, inner_;
  double max_tilt_;
  int ratio_ = 1;
  AttitudeSetpoint setpoint_;
  Eigen::Matrix<double, 6, 1> att_ref_;
  int setpoint_column_ = -1;
  Eigen::VectorXd sent_;  // the setpoint the outer loop sends
};

}  // namespace

void RegisterCascade(StructureRegistry& registry) {
  registry.Register("cascade",
                    "quadrotor: outer translational loop (control.outer) -> thrust and attitude "
                    "setpoint -> inner attitude loop (control.inner)",
                    [](const StructureContext& c) { return std::make_unique<Cascade>(c); });
}

}  // namespace epc::structures
