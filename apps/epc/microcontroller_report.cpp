#include "microcontroller_report.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "commands.hpp"

namespace fs = std::filesystem;

namespace epc::app {
namespace {

std::string Number(double v, const char* format = "%.4g") {
  char buf[48];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

std::string Shell(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  return nlohmann::json::parse(in);
}

// "text / data / bss" of the replay summary's firmware_bytes, or why they are missing (null or
// negative when arm-none-eabi-size did not run: a size is never shown as "-1").
std::string FirmwareSections(const nlohmann::json& bytes) {
  const auto known = [&](const char* key) {
    return bytes.is_object() && bytes.contains(key) && bytes.at(key).is_number_integer() &&
           bytes.at(key).get<long>() >= 0;
  };
  if (!known("text") || !known("data") || !known("bss")) {
    return "not measured (arm-none-eabi-size missing)";
  }
  return std::to_string(bytes.at("text").get<long>()) + " / " +
         std::to_string(bytes.at("data").get<long>()) + " / " +
         std::to_string(bytes.at("bss").get<long>());
}

}  // namespace

std::string MicrocontrollerSection(const std::string& work_dir) {
  std::ostringstream md;
  md << "## ch6_crazyflie_line on the microcontroller (Table 6.6, Sect. 6.3)\n\n";
  const fs::path script =
      fs::path(ScenarioDirectory()).parent_path() / "embedded" / "scripts" / "replay.sh";
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!fs::exists(script) || ec) {
    md << "Not run: the replay script " << script.string() << " or this program's path ("
       << (ec ? ec.message() : self.string()) << ") is unavailable.\n\n";
    return md.str();
  }
  std::vector<std::string> missing;
  for (const char* tool : {"arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm"}) {
    const std::string probe = std::string("command -v ") + tool + " > /dev/null 2>&1";
    if (std::system(probe.c_str()) != 0) missing.emplace_back(tool);
  }
  if (!missing.empty()) {
    md << "Not run: missing";
    for (const std::string& t : missing) md << " `" << t << "`";
    md << " (scripts/install_deps.sh installs gcc-arm-none-eabi, libnewlib-arm-none-eabi and "
          "qemu-system-arm).\n\n";
    return md.str();
  }
  fs::create_directories(work_dir);
  const std::string log = (fs::path(work_dir) / "replay.log").string();
  for (const char* step : {"build-db", "qemu", "qemu --cached"}) {
    std::fprintf(stderr, "epc reproduce: microcontroller replay: %s\n", step);
    const std::string mode = std::string(step).substr(0, std::string(step).find(' '));
    const std::string flag =
        std::string(step).find("--cached") != std::string::npos ? " --cached" : "";
    const std::string cmd = "bash " + Shell(script.string()) + " " + mode + " " +
                            Shell(self.string()) + " " + Shell(work_dir) + flag + " >> " +
                            Shell(log) + " 2>&1";
    const int rc = std::system(cmd.c_str());
    if (rc != 0) {
      md << "Not reproduced: the replay step `" << step << "` failed (status " << rc
         << "); its output is in " << log << ".\n\n";
      return md.str();
    }
  }
  try {
    const fs::path w(work_dir);
    const nlohmann::json line = ReadJson(w / "qemu" / "line" / "replay_summary.json");
    const nlohmann::json fast = ReadJson(w / "qemu" / "fast" / "replay_summary.json");
    const nlohmann::json cached = ReadJson(w / "qemu-cached" / "line" / "replay_summary.json");
    const nlohmann::json exp = ReadJson(w / "qemu" / "line" / "export.json");
    const nlohmann::json exp_cached = ReadJson(w / "qemu-cached" / "line" / "export.json");
    const auto& bytes = exp.at("bytes");
    const auto row = [&](const std::string& what, const std::string& thesis, const std::string& a,
                         const std::string& b) {
      md << "| " << what << " | " << thesis << " | " << a << " | " << b << " |\n";
    };
    const auto instr = [](const nlohmann::json& s) {
      const auto& i = s.at("instructions_per_query");
      return Number(i.at("mean").get<double>(), "%.0f") + " / " +
             Number(i.at("p99").get<double>(), "%.0f") + " / " +
             Number(i.at("max").get<double>(), "%.0f");
    };
    const auto ms = [](const nlohmann::json& s) {
      const auto& t = s.at("ms_at_168mhz");
      return Number(t.at("mean").get<double>(), "%.3f") + " / " +
             Number(t.at("max").get<double>(), "%.3f");
    };
    const auto agree = [](const nlohmann::json& s) {
      return std::to_string(s.at("index_mismatches").get<long>()) + " / " +
             Number(s.at("max_command_difference").get<double>(), "%.2g");
    };
    md << "The STM32F405 firmware (embedded/, C99, float) in `qemu-system-arm -machine "
          "netduinoplus2 -icount`, replaying two recorded host runs of "
       << line.at("queries").get<long>()
       << " queries each: the scenario's line (the thesis's trial) and the same line at 0.8 m/s, "
          "beyond the velocity limit and the database's build speeds. Instruction counts, not "
          "cycles: QEMU models neither flash wait states nor the FPU pipeline; the times assume "
          "one instruction per cycle at 168 MHz. The thesis's time is the whole position loop's "
          "on the Crazyflie.\n\n"
       << "| | thesis (Crazyflie) | ours: line | ours: line at 0.8 m/s |\n|---|---|---|---|\n";
    row("entries", "191", std::to_string(exp.at("entries").get<long>()), "same database");
    row("active sets + successor lists, bytes", "3,900",
        Number(bytes.at("database").get<double>(), "%.0f"), "");
    row("with what the query needs at run time (A, B, weights, bounds), bytes", "",
        Number(bytes.at("with_problem").get<double>(), "%.0f"), "");
    row("with cached matrices, bytes", "8,800",
        Number(exp_cached.at("bytes").at("with_caches").get<double>(), "%.0f"), "");
    row("coverage", "97.443%", Number(100.0 * line.at("coverage").get<double>(), "%.3f") + "%",
        Number(100.0 * fast.at("coverage").get<double>(), "%.3f") + "%");
    row("safety calls", "217", std::to_string(line.at("safety_calls").get<long>()),
        std::to_string(fast.at("safety_calls").get<long>()));
    row("candidates per query, mean / max", "9 successors on average",
        Number(line.at("candidates").at("mean").get<double>(), "%.3g") + " / " +
            std::to_string(line.at("candidates").at("max").get<long>()),
        Number(fast.at("candidates").at("mean").get<double>(), "%.3g") + " / " +
            std::to_string(fast.at("candidates").at("max").get<long>()));
    row("instructions per query, mean / p99 / max", "", instr(line), instr(fast));
    row("ms at 168 MHz, mean / max", "3.956 (std 5.212)", ms(line), ms(fast));
    row("same, with cached matrices", "", ms(cached), "");
    row("firmware text / data / bss, bytes", "", FirmwareSections(line.at("firmware_bytes")), "");
    row("stack high-water mark, bytes", "",
        std::to_string(line.at("stack_high_water_bytes").get<long>()),
        std::to_string(fast.at("stack_high_water_bytes").get<long>()));
    row("controller index mismatches / largest command difference vs the host", "", agree(line),
        agree(fast));
    md << "\nProduced by `bash embedded/scripts/replay.sh build-db|qemu [--cached]`; files in "
       << work_dir << ".\n\n";
  } catch (const std::exception& e) {
    md << "Not reproduced: the replay's summary could not be read (" << e.what() << ").\n\n";
  }
  return md.str();
}

}  // namespace epc::app
