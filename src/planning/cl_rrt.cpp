#include "epc/planning/cl_rrt.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <nanoflann.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "epc/core/check.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/planning/cl_rrt_stop.hpp"
#include "epc/planning/flat_segment.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {
namespace {

std::uint64_t SplitMix(std::uint64_t* s) {
  std::uint64_t z = (*s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

double Uniform(std::uint64_t* s) { return static_cast<double>(SplitMix(s) >> 11) * 0x1.0p-53; }

using Node = ClRrtNode;

/// What a branch steers to: a flat state or a state in the box.
struct BranchTarget {
  FlatState flat;
  Eigen::VectorXd state;
};

/// The reference a branch follows from its node to its target: the flat segment, or the target
/// state held from the branch's start (a setpoint step).
class BranchReference {
 public:
  BranchReference(const ClRrtProblem& p, const ClRrtSettings& s, const Node& start,
                  const BranchTarget& target)
      : flat_(p.flat_sampling()) {
    if (flat_) {
      segment_.emplace(start.flat, target.flat,
                       FlatSegment::Bounds{s.max_speed, s.max_acceleration,
                                           std::min(0.2, s.segment_duration_s)});
      length_ = std::min(segment_->duration(), s.segment_duration_s);
    } else {
      to_ = target.state;
      length_ = s.segment_duration_s;
    }
  }

  double length() const { return length_; }  ///< how long the branch runs, s

  /// The reference state and nominal input at time t along the branch.
  void At(const ClRrtProblem& p, double t, Eigen::Ref<Eigen::VectorXd> x,
          Eigen::Ref<Eigen::VectorXd> u) const {
    if (flat_) {
      p.spec.flat_reference(segment_->Evaluate(t), x, u);
      return;
    }
    x = to_;
    u = p.spec.u_nominal;
  }

  /// The setpoint of a held window at time t (its value, zero derivatives).
  void HeldAt(const ClRrtProblem& p, double t, Eigen::Ref<Eigen::VectorXd> x,
              Eigen::Ref<Eigen::VectorXd> u) const {
    if (!flat_) return At(p, t, x, u);
    FlatState held;
    held.position = segment_->Evaluate(t).position;
    p.spec.flat_reference(held, x, u);
  }

  /// Where the tree's new node stands after `t` seconds of the branch.
  void EndAt(double t, Node* node) const {
    if (flat_) {
      node->flat = segment_->Evaluate(std::min(segment_->duration(), t));
    } else {
      node->r = to_;
    }
  }

 private:
  bool flat_;
  std::optional<FlatSegment> segment_;
  Eigen::VectorXd to_;
  double length_ = 0.0;
};

/// nanoflann's view of the nodes' keys (`dim` numbers each).
struct NodeCloud {
  std::size_t dim = 1;
  std::vector<double> points;
  std::size_t kdtree_get_point_count() const { return points.size() / dim; }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return points[i * dim + d]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using NodeIndex =
    nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann::L2_Simple_Adaptor<double, NodeCloud>,
                                               NodeCloud, -1, std::uint32_t>;

using StepEvent = ClRrtStepEvent;
using BranchResult = ClRrtBranch;

/// What the workers read during a round (written only between rounds).
struct RoundView {
  const ExplicitDatabase* database = nullptr;
  const std::vector<int>* usage_order = nullptr;
  long round = 0;
};

/// One thread's closed-loop simulator with its replica of the database's laws.
class Worker {
 public:
  explicit Worker(const ClRrtProblem& p)
      : p_(p),
        n_(p.problem.state_size),
        m_(p.problem.input_size),
        N_(p.problem.horizon),
        layout_{p.problem.num_state_rows(), p.problem.num_variables()},
        model_(p.spec.model),
        builder_(p.problem),
        query_(layout_, p.kkt) {
    data_.model = &model_;
    data_.x0 = p.spec.x_nominal;
    data_.x_nominal = p.spec.x_nominal;
    data_.u_nominal = p.spec.u_nominal;
    data_.reference = p.spec.x_nominal.replicate(1, N_);
    data_.u_compensation = Eigen::VectorXd::Zero(m_);
    reference_input_ = Eigen::MatrixXd::Zero(m_, N_);
    builder_.Build(data_, &qp_);
    EPC_CHECK(query_.SetStructure(qp_), "CL-RRT: the condensed Hessian is not positive definite");
    solver_.Setup(layout_.num_variables, layout_.num_state_rows, p.qp);
    if (!p.relinearize) {
      EPC_CHECK(solver_.SetHessian(qp_.H),
                "CL-RRT: the condensed Hessian is not positive definite");
    }
  }

  /// Appends entries the merge added (in database order).
  void Sync(const std::vector<ExperienceElement>& added) {
    for (const ExperienceElement& e : added) {
      elements_.push_back(e);
      ExperienceElement& mine = elements_.back();
      mine.last_violated = mine.last_dual = mine.last_violated_pair = -1;
      mine.law_version = p_.relinearize ? -1 : query_.model_version();
    }
  }

  BranchResult Run(const Node& start, const BranchTarget& target, const ClRrtSettings& s,
                   const RoundView& view, ClRrtStopRequest* stop) {
    BranchResult out;
    out.start_controller = start.controller;
    const int base = static_cast<int>(elements_.size());
    const BranchReference segment(p_, s, start, target);
    const double h = p_.spec.dt;
    // The branch follows its segment, for at most T (Alg. 6.1 line 8).
    const double length = segment.length();
    const long steps = std::max(1L, std::lround(length / p_.period));
    const auto lo = p_.problem.input_lower.col(0);
    const auto hi = p_.problem.input_upper.col(0);
    Eigen::VectorXd x = start.x, u_prev = start.u, u(m_), next(n_);
    int j = start.controller;
    out.events.reserve(static_cast<std::size_t>(steps));
    long done = 0;
    for (long k = 0; k < steps; ++k, ++done) {
      if (k % kClRrtStopPollSteps == 0 && !stop->KeepGoing()) {
        elements_.resize(static_cast<std::size_t>(base));
        return out;  // the build throws ClRrtStopped after the round
      }
      const double t = static_cast<double>(k) * p_.period;
      if (p_.spec.reference_hold) {
        // The segment is the setpoint's path: its value now, held with zero derivatives.
        segment.HeldAt(p_, t + h, data_.reference.col(0), reference_input_.col(0));
        for (int c = 1; c < N_; ++c) {
          data_.reference.col(c) = data_.reference.col(0);
          reference_input_.col(c) = reference_input_.col(0);
        }
      } else {
        for (int c = 0; c < N_; ++c) {
          segment.At(p_, t + (c + 1) * h, data_.reference.col(c), reference_input_.col(c));
        }
      }
      // The references are drawn from X^N (Sect. 6.1.2): a segment whose window leaves the state
      // constraints ends the branch here, as an RRT extension stops at an obstacle. Followed
      // further, the loop is pushed against (and, by model error, past) the bounds, and the tree
      // fills with infeasible QPs and active sets no feasible reference ever needs.
      if (s.references_in_state_bounds && !ReferenceInsideStateBounds()) {
        out.truncated = true;
        break;
      }
      data_.x0 = x;
      SetInputReference(p_.problem, reference_input_, &data_);
      if (p_.relinearize) {
        p_.spec.linearize(x, u_prev, h, &model_);
        builder_.Build(data_, &qp_);
        query_.SetStructure(qp_);
      } else {
        builder_.UpdateOffsets(data_, &qp_);
      }
      query_.SetOffsets(qp_);
      const int found = Search(j, base, view);
      if (found >= 0) {
        u = p_.spec.u_nominal + query_.solution().head(m_);
        out.events.push_back({found, false});
        j = found;
      } else {
        ++out.qp_solves;
        if (p_.relinearize && !solver_.SetHessian(qp_.H)) return out;
        const QpResult& r = solver_.Solve(qp_.h, qp_.SB, qp_.state_lower, qp_.state_upper,
                                          qp_.input_lower, qp_.input_upper);
        if (r.status != QpStatus::kSolved) {
          u = p_.spec.u_nominal + query_.unconstrained().head(m_);
          out.events.push_back({-1, false});
        } else {
          u = p_.spec.u_nominal + r.z.head(m_);
          ExperienceElement e;
          ToOneSidedRows(r.active_set, layout_, &e.rows);
          e.SetRows(e.rows, layout_);
          const bool usable = p_.relinearize || query_.ComputeLaw(&e);
          if (!usable) {
            out.events.push_back({-2, false});
          } else {
            elements_.push_back(e);
            out.events.push_back({static_cast<int>(elements_.size()) - 1, true});
            j = static_cast<int>(elements_.size()) - 1;
          }
        }
      }
      u = u.cwiseMax(lo).cwiseMin(hi);
      p_.spec.simulate(x, u, p_.period, &next);
      if (!next.allFinite()) {
        elements_.resize(static_cast<std::size_t>(base));
        return out;
      }
      x = next;
      u_prev = u;
    }
    out.created.assign(elements_.begin() + base, elements_.end());
    elements_.resize(static_cast<std::size_t>(base));
    if (done == 0) return out;  // no step inside X: no new node
    out.end.x = x;
    out.end.u = u_prev;
    segment.EndAt(static_cast<double>(done) * p_.period, &out.end);
    out.end.controller = j;  // a replica index; the merge maps it
    out.valid = true;
    return out;
  }

 private:
  bool ReferenceInsideStateBounds() const {
    const MpcProblem& pr = p_.problem;
    for (int c = 0; c < N_; ++c) {
      for (int b = 0; b < pr.num_bounded_states(); ++b) {
        const double r = data_.reference(pr.bounded_states[static_cast<std::size_t>(b)], c);
        if (r < pr.state_lower(b, c) || r > pr.state_upper(b, c)) return false;
      }
    }
    return true;
  }

  // The previous controller, its successors, every other entry by usage, then this branch's new
  // entries (newest first). The order changes the search's cost, not its decision.
  int Search(int j, int base, const RoundView& view) {
    ++stamp_;
    if (seen_.size() < elements_.size()) seen_.resize(elements_.size(), 0);
    const auto tryOne = [&](int i) {
      if (seen_[i] == stamp_) return false;
      seen_[i] = stamp_;
      return query_.Evaluate(&elements_[i], !p_.relinearize);
    };
    if (j >= 0 && tryOne(j)) return j;
    if (j >= 0 && j < base) {
      if (succ_round_.size() < static_cast<std::size_t>(base)) {
        succ_round_.resize(static_cast<std::size_t>(base), -1);
        succ_.resize(static_cast<std::size_t>(base));
      }
      if (succ_round_[j] != view.round) {
        succ_[j] = view.database->Successors(j);
        succ_round_[j] = view.round;
      }
      for (int i : succ_[j]) {
        if (tryOne(i)) return i;
      }
    }
    for (int i : *view.usage_order) {
      if (tryOne(i)) return i;
    }
    for (int i = static_cast<int>(elements_.size()) - 1; i >= base; --i) {
      if (tryOne(i)) return i;
    }
    return -1;
  }

  const ClRrtProblem& p_;
  int n_, m_, N_;
  ConstraintLayout layout_;
  AffineModel model_;
  CondensedQpBuilder builder_;
  MpcStepData data_;
  CondensedQp qp_;
  KktQuery query_;
  DenseQpSolver solver_;
  Eigen::MatrixXd reference_input_;
  std::vector<ExperienceElement> elements_;
  std::vector<long> seen_;
  long stamp_ = 0;
  std::vector<std::vector<int>> succ_;
  std::vector<long> succ_round_;
};

}  // namespace

std::function<void(const Eigen::VectorXd&, const Eigen::VectorXd&, double, Eigen::VectorXd*)>
AffineSimulator(const ControlLoopSpec& spec) {
  const AffineModel& model = spec.model;
  const auto n = model.A.rows();
  EPC_CHECK(n > 0 && model.A.cols() == n && model.B.rows() == n && model.c.size() == n &&
                spec.x_nominal.size() == n && spec.u_nominal.size() == model.B.cols() &&
                spec.dt > 0.0,
            "the loop of model '" << spec.model_name << "' has no affine model to simulate");
  return [model, dt = spec.dt, x_star = spec.x_nominal, u_star = spec.u_nominal,
          name = spec.model_name](const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                  double duration, Eigen::VectorXd* next) {
    const double steps = std::round(duration / dt);
    EPC_CHECK(steps >= 1.0 && std::abs(steps * dt - duration) <= 1e-9 * std::max(1.0, duration),
              "model '" << name << "': its affine model steps dt = " << dt
                        << " s, which does not divide " << duration << " s");
    Eigen::VectorXd dx = x - x_star;
    const Eigen::VectorXd drive = model.B * (u - u_star) + model.c;
    for (long k = 0; k < static_cast<long>(steps); ++k) dx = model.A * dx + drive;
    *next = x_star + dx;
  };
}

void ClRrtSettings::Validate() const {
  EPC_CHECK(sample_lower.size() == sample_upper.size() && sample_lower.size() > 0,
            "ClRrtSettings: sample_lower and sample_upper must have the same size");
  EPC_CHECK(sample_lower.allFinite() && sample_upper.allFinite() &&
                (sample_lower.array() <= sample_upper.array()).all(),
            "ClRrtSettings: the sample box must be finite with lower <= upper");
  EPC_CHECK(std::isfinite(max_speed) && max_speed > 0.0, "ClRrtSettings.max_speed must be > 0");
  EPC_CHECK(std::isfinite(max_acceleration) && max_acceleration > 0.0,
            "ClRrtSettings.max_acceleration must be > 0");
  EPC_CHECK(std::isfinite(segment_duration_s) && segment_duration_s > 0.0 &&
                segment_duration_s <= kMaxSegmentDurationS,
            "ClRrtSettings.segment_duration_s must be in (0, " << kMaxSegmentDurationS << "], got "
                                                               << segment_duration_s);
  EPC_CHECK(consecutive_covered >= 1, "ClRrtSettings.consecutive_covered must be >= 1");
  EPC_CHECK(max_branches >= 1, "ClRrtSettings.max_branches must be >= 1");
  EPC_CHECK(threads >= 1 && threads <= 256, "ClRrtSettings.threads must be in [1, 256]");
}

void ClRrtProblem::Validate() const {
  problem.Validate();
  EPC_CHECK(!model_name.empty(), "ClRrtProblem.model_name must not be empty");
  EPC_CHECK(spec.simulate, "the loop of model '" << model_name << "' has nothing to simulate");
  EPC_CHECK(!flat_sampling() || !spec.flat_channels.empty(),
            "the loop of model '" << model_name << "' has a flat-output map but no flat channels");
  EPC_CHECK(!relinearize || spec.linearize,
            "the loop of model '" << model_name << "' cannot be relinearized");
  EPC_CHECK(std::isfinite(period) && period > 0.0, "ClRrtProblem.period must be > 0");
  EPC_CHECK(spec.dt > 0.0, "ClRrtProblem.spec.dt must be > 0");
  for (int c : spec.flat_channels) {
    EPC_CHECK(c >= 0 && c < 3, "ClRrtProblem: flat channel " << c << " is not in 0..2");
  }
  kkt.Validate();
  qp.Validate();
}

ExplicitDatabase BuildExplicitDatabase(const ClRrtProblem& p, const ClRrtSettings& s,
                                       const std::function<void(const ClRrtProgress&)>& progress) {
  p.Validate();
  s.Validate();
  const long box = p.flat_sampling() ? 3 : p.problem.state_size;
  EPC_CHECK(s.sample_lower.size() == box,
            "the sample box (sample_lower, sample_upper) needs "
                << box
                << (p.flat_sampling() ? " entries, one per flat channel"
                                      : " entries, one per state (the loop has no flat-output "
                                        "map: references are drawn in the state box)")
                << ", got " << s.sample_lower.size());
  const auto t0 = std::chrono::steady_clock::now();
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  ExplicitDatabase db(
      ExplicitProblemSignature::Of(p.model_name, p.problem, p.spec.model, p.spec.dt));

  // The tree, rooted at the flat state at rest (or at x*, u* in the state box).
  const bool flat = p.flat_sampling();
  std::vector<Node> nodes;
  NodeCloud cloud;
  const int dim = static_cast<int>(p.spec.flat_channels.size());
  const int n = p.problem.state_size;
  cloud.dim = static_cast<std::size_t>(flat ? 2 * dim : n);
  // Nodes are compared by their flat outputs and rates (or, in the state box, by their states),
  // each scaled by its sampling range.
  std::vector<double> key(cloud.dim);
  const auto Key = [&](const Node& node) {
    if (flat) {
      for (int d = 0; d < dim; ++d) {
        const int c = p.spec.flat_channels[d];
        const double width = std::max(1e-9, s.sample_upper(c) - s.sample_lower(c));
        key[d] = node.flat.position(c) / width;
        key[dim + d] = node.flat.velocity(c) / (2.0 * s.max_speed);
      }
    } else {
      for (int i = 0; i < n; ++i) {
        key[i] = node.x(i) / std::max(1e-9, s.sample_upper(i) - s.sample_lower(i));
      }
    }
    return key.data();
  };
  NodeIndex index(static_cast<int>(cloud.dim), cloud,
                  nanoflann::KDTreeSingleIndexAdaptorParams(10));
  const auto add_node = [&](Node node) {
    const double* k = Key(node);
    cloud.points.insert(cloud.points.end(), k, k + cloud.dim);
    nodes.push_back(std::move(node));
    const auto i = static_cast<std::uint32_t>(nodes.size() - 1);
    index.addPoints(i, i);
  };
  {
    Node root;
    root.x = Eigen::VectorXd::Zero(p.problem.state_size);
    root.u = Eigen::VectorXd::Zero(p.problem.input_size);
    if (flat) {
      p.spec.flat_reference(p.root, root.x, root.u);
      root.flat = p.root;
    } else {
      root.x = p.spec.x_nominal;
      root.u = p.spec.u_nominal;
      root.r = p.spec.x_nominal;
    }
    root.u = root.u.cwiseMax(p.problem.input_lower.col(0)).cwiseMin(p.problem.input_upper.col(0));
    add_node(std::move(root));
  }

  // The round's branches run on this process's threads, or where the installed executor says.
  ThreadRoundExecutor threads;
  ClRrtRoundExecutor& executor =
      CurrentClRrtRoundExecutor() != nullptr ? *CurrentClRrtRoundExecutor() : threads;
  std::vector<std::unique_ptr<Worker>> workers;
  for (int w = 0; w < executor.Workers(s.threads); ++w) {
    workers.push_back(std::make_unique<Worker>(p));
  }

  ExplicitBuildStats& stats = db.stats();
  long covered = 0, sample = 0, round = 0;
  double last_report = 0.0;
  bool done = false;
  std::vector<int> usage = db.usage_order();
  ClRrtStopRequest stop;
  const auto throw_if_stopped = [&] {
    if (!stop.KeepGoing()) {
      throw ClRrtStopped("the database build was stopped after " + std::to_string(stats.branches) +
                         " branches (" + std::to_string(stats.steps) + " steps)");
    }
  };
  while (!done) {
    throw_if_stopped();
    // Draw the round's targets and parents in sample order (deterministic).
    const int count = static_cast<int>(std::min<long>(s.threads, s.max_branches - stats.branches));
    std::vector<BranchTarget> targets(static_cast<std::size_t>(count));
    // The nearest node to each branch's draw is found where the branch runs: the search is the
    // largest part of a round outside the simulation on a large tree (68% of the replicated work
    // at 343,000 nodes), and only the thread or rank that simulates a branch needs its parent.
    // The index is read-only during a round (nanoflann's searches are const), so the result is
    // the same wherever the search runs.
    std::vector<double> queries(static_cast<std::size_t>(count) * cloud.dim);
    for (int b = 0; b < count; ++b) {
      std::uint64_t state = s.seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(sample++);
      BranchTarget target;
      Node probe;  // the target as a node, for the nearest-node query
      if (flat) {
        target.flat.position = p.root.position;
        for (int d = 0; d < dim; ++d) {
          const int c = p.spec.flat_channels[d];
          target.flat.position(c) =
              s.sample_lower(c) + (s.sample_upper(c) - s.sample_lower(c)) * Uniform(&state);
        }
        for (int d = 0; d < dim; ++d) {
          target.flat.velocity(p.spec.flat_channels[d]) =
              s.max_speed * (2.0 * Uniform(&state) - 1.0);
        }
        const double speed = target.flat.velocity.norm();
        if (speed > s.max_speed) target.flat.velocity *= s.max_speed / speed;
        probe.flat = target.flat;
      } else {
        // The start and the setpoint are drawn apart: the node nearest a uniform draw (the
        // tree's Voronoi bias spreads the starts over the box) steps to an independent uniform
        // target, so the steps stay as large as the box allows as the tree fills.
        probe.x.resize(n);
        target.state.resize(n);
        for (int i = 0; i < n; ++i) {
          probe.x(i) =
              s.sample_lower(i) + (s.sample_upper(i) - s.sample_lower(i)) * Uniform(&state);
        }
        for (int i = 0; i < n; ++i) {
          target.state(i) =
              s.sample_lower(i) + (s.sample_upper(i) - s.sample_lower(i)) * Uniform(&state);
        }
      }
      const double* query = Key(probe);
      std::copy(query, query + cloud.dim,
                queries.begin() + static_cast<std::ptrdiff_t>(b * cloud.dim));
      targets[b] = target;
    }
    const RoundView view{&db, &usage, ++round};
    std::vector<BranchResult> results = executor.RunRound(round, count, [&](int b, int w) {
      std::uint32_t nearest = 0;
      double dist = 0.0;
      nanoflann::KNNResultSet<double, std::uint32_t> result(1);
      result.init(&nearest, &dist);
      index.findNeighbors(result, queries.data() + static_cast<std::size_t>(b) * cloud.dim,
                          nanoflann::SearchParams());
      return workers[w]->Run(nodes[nearest], targets[b], s, view, &stop);
    });
    if (stop.stopped()) throw_if_stopped();  // the round's branches were cut short

    // Merge in sample order.
    std::vector<ExperienceElement> added;
    const int base = db.size();
    for (BranchResult& r : results) {
      ++stats.branches;
      stats.qp_solves += r.qp_solves;
      stats.truncated_branches += r.truncated ? 1 : 0;
      const int size_before = db.size();
      std::vector<int> map(r.created.size(), -1);
      std::vector<char> fresh(r.created.size(), 0);
      for (std::size_t i = 0; i < r.created.size() && r.valid; ++i) {
        const int existing = db.Find(r.created[i].rows);
        if (existing >= 0) {
          map[i] = existing;
        } else {
          map[i] = db.Add(r.created[i].rows);
          fresh[i] = 1;
          added.push_back(r.created[i]);
        }
      }
      const auto global = [&](int entry) {
        return entry < base ? entry : map[static_cast<std::size_t>(entry - base)];
      };
      int prev = r.start_controller;
      for (const StepEvent& e : r.events) {
        ++stats.steps;
        if (e.entry < 0) {
          ++stats.infeasible_steps;
          continue;
        }
        if (!r.valid && e.entry >= base) continue;  // a dropped branch's own entries
        const int g = global(e.entry);
        if (e.created && fresh[static_cast<std::size_t>(e.entry - base)]) {
          covered = 0;
        } else {
          db.CountTransition(prev, g);
          ++covered;
        }
        prev = g;
      }
      if (r.valid) {
        // Entries another branch of the round created first are not growth.
        if (db.size() > size_before) stats.growth.emplace_back(stats.branches, db.size());
        r.end.controller = r.end.controller < 0 ? -1 : global(r.end.controller);
        add_node(std::move(r.end));
      }
      if (covered >= s.consecutive_covered || stats.branches >= s.max_branches) {
        done = true;
        break;
      }
    }
    for (auto& w : workers) w->Sync(added);
    if (!added.empty()) usage = db.usage_order();
    if (progress && (elapsed() - last_report >= 1.0 || done)) {
      last_report = elapsed();
      progress({stats.branches, stats.steps, covered, db.size(), last_report});
    }
  }
  stats.seconds = elapsed();
  return db;
}

}  // namespace epc
