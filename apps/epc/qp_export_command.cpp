// `epc qp-export`: writes the QPs met along a closed loop as JSON (format in README.md).
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "commands.hpp"
#include "epc/io/qp_sequence_json.hpp"
#include "epc/io/read_file.hpp"

namespace epc::app {
namespace {

// The whole sequence is held in memory, as a JSON document and as text, before it is written:
// a request whose file could exceed the limit the reader takes (kMaxQpSequenceFileBytes) is
// refused from its sizes, before the closed loop runs. Every file qp-export writes reads back.
void CheckOutputSize(const StandardMpc& mpc, int steps) {
  const MpcProblem& p = mpc.problem;
  const long variables = static_cast<long>(p.horizon) * p.input_size;
  const std::uint64_t bound =
      QpSequenceJsonBytesBound(p.state_size, variables, p.num_state_rows(), steps);
  if (bound <= kMaxQpSequenceFileBytes) return;
  const std::uint64_t one =
      QpSequenceJsonBytesBound(p.state_size, variables, p.num_state_rows(), 1);
  const std::uint64_t zero =
      QpSequenceJsonBytesBound(p.state_size, variables, p.num_state_rows(), 0);
  const std::uint64_t fitting =
      one > kMaxQpSequenceFileBytes ? 0 : (kMaxQpSequenceFileBytes - zero) / (one - zero);
  throw std::invalid_argument(
      "qp-export: --steps " + std::to_string(steps) + " at --horizon " + std::to_string(p.horizon) +
      " could write up to " + std::to_string(bound) + " bytes, more than the limit of " +
      DescribeByteLimit(kMaxQpSequenceFileBytes) + " a QP sequence file may have; " +
      (fitting > 0 ? "ask for at most " + std::to_string(fitting) + " steps or a shorter --horizon"
                   : "ask for a shorter --horizon"));
}

}  // namespace

void RegisterQpExportCommand(CLI::App& app) {
  struct Options {
    std::string problem = "crazyflie-hover";
    int horizon = 15;
    int steps = 300;
    bool no_state_bounds = false;
    std::string out;
  };
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "qp-export", "Write the QPs of a closed-loop linear MPC run as JSON for other solvers");
  cmd->add_option("--problem", opts->problem, "pendulum, attitude or crazyflie-hover")
      ->check(CLI::IsMember({"pendulum", "attitude", "crazyflie-hover"}))
      ->capture_default_str();
  cmd->add_option("--horizon", opts->horizon, "MPC horizon N")
      ->check(CLI::Range(1, 200))
      ->capture_default_str();
  cmd->add_option("--steps", opts->steps, "closed-loop steps K")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  cmd->add_flag("--no-state-bounds", opts->no_state_bounds, "input bounds only");
  cmd->add_option("--out", opts->out, "output JSON file")->required();
  cmd->callback([opts] {
    const StandardMpc mpc = MakeStandardMpc(opts->problem, opts->horizon, !opts->no_state_bounds);
    CheckOutputSize(mpc, opts->steps);
    const QpSequence seq = RecordClosedLoopQps(mpc, opts->steps);
    WriteQpSequenceJson(seq, opts->out);
    int solved = 0;
    long active = 0;
    for (const RecordedQp& s : seq.steps) {
      solved += s.status == QpStatus::kSolved;
      active += static_cast<long>(s.active_set.size());
    }
    std::printf(
        "wrote %s: %zu QPs (%s, N=%d, %ld variables, %ld rows + bounds), %d solved, "
        "%.1f active constraints on average\n",
        opts->out.c_str(), seq.steps.size(), seq.problem.c_str(), seq.horizon,
        static_cast<long>(seq.H.rows()), static_cast<long>(seq.A.rows()), solved,
        static_cast<double>(active) / static_cast<double>(seq.steps.size()));
  });
}

}  // namespace epc::app
