// atrs evaluate: every method on every instance of one or more problem sets, same solver settings,
// same decision cadence and budget; results.json (per method, per group and overall),
// instances.csv (one row per method x instance) and table.md (the paper's Table II layout, each
// measure as the mean with failures at the cap, the mean over the instances every method solves
// and the median). --modes runs the whole evaluation once per solver mode (ADMM alone, polished),
// each into its own OUT/<mode>/.
// The evaluation itself is rl::evaluate (atrs/rl/evaluation.hpp: methods, jobs, MPI sharing);
// this command parses, loads and writes.
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/evaluation.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"
#include "progress.hpp"

namespace atrs::apps {

namespace {

std::atomic<bool> g_eval_stop{false};

/// The non-empty entries of a comma-separated list, in order.
std::vector<std::string> comma_list(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}
extern "C" void on_eval_sigint(int) { g_eval_stop.store(true); }

struct EvaluateOptions {
  std::vector<std::string> problems;
  std::string methods = "top,heuristic,atrs";
  std::string policy;
  std::string config;
  std::string solver;
  std::string modes;
  bool policy_solver = false;
  double min_time_tightness = -1;
  std::string infeasible_split = "on";
  std::string policy_evaluation = "direct";
  std::string out;
  int threads = 1;
  int jobs = 1;
  int limit = 0;
  int trace_instance = 0;
};

}  // namespace

Command register_evaluate(CLI::App& app) {
  auto o = std::make_shared<EvaluateOptions>();
  app.add_option("-p,--problems", o->problems, "Problem set(s) (atrs-problems/1 JSON)")->required()->check(CLI::ExistingFile);
  app.add_option("-m,--methods", o->methods, "Comma-separated: top, heuristic, rule, atrs, atrs-noinflation");
  app.add_option("--policy", o->policy, "TorchScript policy (atrs export) for atrs and atrs-noinflation");
  app.add_option("-c,--config", o->config, "Training settings JSON whose env (solver, cadence) and demo.rule (the rule method) are used (default: built-in)")
      ->check(CLI::ExistingFile);
  app.add_option("-s,--solver", o->solver,
                 "Solver settings JSON (atrs plan -c format) for every method, replacing the config's env.solver")
      ->check(CLI::ExistingFile);
  app.add_option("--modes", o->modes,
                 "Comma-separated solver modes, each a whole evaluation into OUT/<mode>/: admm (the ADMM alone, "
                 "stop.polish off: the paper's comparison) and polished (stop.polish on: what users run), both "
                 "on the solver settings otherwise given (default: those settings as they are, into OUT)");
  app.add_flag("--policy-solver", o->policy_solver,
               "Every method runs with the solver settings the policy was trained with (recorded by atrs export)");
  app.add_option("--min-time-tightness", o->min_time_tightness,
                 "The atrs methods' gate: no split while the chain's time tightness is below this, in [0, 4] "
                 "(default: the one the policy file records, none if it records none)")
      ->check(CLI::Range(0.0, 4.0));
  app.add_option("--infeasible-split", o->infeasible_split,
                 "on (default) or off: the atrs methods split as the blind rule where the certificate proves the "
                 "structure infeasible and the policy bids nothing (rl::EnvSettings::split_if_infeasible)")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--policy-evaluation", o->policy_evaluation,
                 "direct (default: the exported weights through BLAS, when the file is atrs export's) or torchscript "
                 "(the file's forward() through LibTorch); they round differently, which moves a few split runs")
      ->check(CLI::IsMember({"direct", "torchscript"}));
  app.add_option("-o,--out", o->out, "Output directory (results.json, instances.csv, table.md)")->required();
  app.add_option("-t,--threads", o->threads, "Solver threads per instance")->check(CLI::Range(0, 256));
  app.add_option("-j,--jobs", o->jobs,
                 "Runs made at once, each on its own thread with its own copy of the policy (default 1; the "
                 "results do not depend on it, the wall times do once jobs x threads exceed the cores)")
      ->check(CLI::Range(1, 256));
  app.add_option("--trace-instance", o->trace_instance,
                 "Instance (index over all sets, in order) whose convergence every method records in convergence.csv")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--limit", o->limit, "Use only the first N instances of each set (0: all)")->check(CLI::NonNegativeNumber);
  return [o]() {
    rl::EvaluationSettings es;
    es.methods = comma_list(o->methods);
    bool needs_policy = false;
    for (const auto& m : es.methods) {
      rl::check_evaluation_method(m, "--methods");
      needs_policy |= m == "atrs" || m == "atrs-noinflation";
    }
    if (es.methods.empty()) throw std::invalid_argument("--methods: no method given");
    if (needs_policy && o->policy.empty()) throw std::invalid_argument("--policy: required by the atrs methods");
    check_writable_directory(o->out, "--out");  // before any work
    std::vector<std::string> modes = comma_list(o->modes);
    for (auto it = modes.begin(); it != modes.end(); ++it) {
      (void)rl::solver_in_mode(CadmmSettings{}, *it, "--modes");  // refused before any work
      if (std::find(modes.begin(), it, *it) != it) throw std::invalid_argument("--modes: '" + *it + "' given twice");
    }
    if (!o->modes.empty() && modes.empty()) throw std::invalid_argument("--modes: no mode given");
    namespace fs = std::filesystem;
    for (const std::string& m : modes) check_writable_directory((fs::path(o->out) / m).string(), "--out");
    if (modes.empty()) modes.push_back("");  // the settings as given, into OUT
    const rl::TrainSettings ts = o->config.empty() ? rl::TrainSettings{} : rl::load_train_settings(o->config);
    es.env = ts.env;
    es.rule = ts.demo.rule;
    if (!o->solver.empty()) es.env.solver = load_settings(o->solver);
    if (o->policy_solver && !o->solver.empty()) throw std::invalid_argument("--policy-solver: not with --solver");
    if (o->policy_solver && !needs_policy) throw std::invalid_argument("--policy-solver: needs an atrs method and --policy");
    es.policy = o->policy;
    es.policy_split_if_infeasible = o->infeasible_split == "on";
    es.policy_evaluation =
        o->policy_evaluation == "torchscript" ? rl::PolicyEvaluation::torchscript : rl::PolicyEvaluation::direct;
    if (needs_policy) {
      rl::set_network_threads(1);
      const rl::TorchScriptPolicy learned(o->policy, es.policy_evaluation);  // refused here if unreadable
      // The solver settings the policy was trained with: its observations depend on them.
      const std::optional<CadmmSettings> trained_solver = learned.training_solver();
      es.policy_min_time_tightness =
          o->min_time_tightness >= 0 ? o->min_time_tightness : learned.min_time_tightness().value_or(0.0);
      if (o->policy_solver) {
        if (!trained_solver)
          throw std::invalid_argument("--policy-solver: " + o->policy +
                                      " records no training solver settings (exported before they were recorded)");
        es.env.solver = *trained_solver;
      } else if (trained_solver && dist::Comm::world().rank() == 0) {
        const nlohmann::json trained = nlohmann::json::parse(settings_to_json(*trained_solver));
        const nlohmann::json used = nlohmann::json::parse(settings_to_json(es.env.solver));
        std::string diff;
        int n = 0;
        for (const auto& d : nlohmann::json::diff(trained, used)) {
          const std::string path = d.value("path", "");
          if (path == "/num_threads" || path == "/max_iterations") continue;
          std::string field = path.substr(1);
          std::replace(field.begin(), field.end(), '/', '.');
          if (n++ < 3) diff += (diff.empty() ? "" : ", ") + field;
        }
        if (n > 0)
          std::fprintf(stderr,
                       "evaluate: note: %s was trained with other solver settings (%s%s); --policy-solver runs "
                       "every method with them\n",
                       o->policy.c_str(), diff.c_str(), n > 3 ? ", ..." : "");
      }
    }
    es.env.solver.num_threads = o->threads;
    es.jobs = o->jobs;
    es.trace_instance = o->trace_instance;

    std::vector<rl::EvaluationItem> items;
    for (const auto& f : o->problems) {
      auto set = load_problem_set(f);
      if (o->limit > 0 && static_cast<int>(set.size()) > o->limit) set.resize(static_cast<std::size_t>(o->limit));
      for (std::size_t i = 0; i < set.size(); ++i) items.push_back({std::move(set[i]), f, static_cast<int>(i)});
    }
    dist::Comm& comm = dist::Comm::world();
    if (comm.rank() == 0)
      std::fprintf(stderr, "evaluate: %zu instances x %zu methods%s\n", items.size(), es.methods.size(),
                   comm.distributed() ? (" on " + std::to_string(comm.size()) + " ranks").c_str() : "");
    const CadmmSettings given = es.env.solver;
    g_eval_stop.store(false);
    StopSignals stop_signals(on_eval_sigint);
    for (const std::string& mode : modes) {
      es.env.solver = mode.empty() ? given : rl::solver_in_mode(given, mode, "--modes");
      const std::string out = mode.empty() ? o->out : (fs::path(o->out) / mode).string();
      if (comm.rank() == 0 && !mode.empty()) std::fprintf(stderr, "evaluate: solver mode %s\n", mode.c_str());
      bool root = true;
      const rl::Evaluation ev = rl::evaluate(items, es, g_eval_stop, progress_bar, &root);
      if (root) {
        if (ev.done < ev.total) std::fprintf(stderr, "\nevaluate: interrupted, writing the %d runs done\n", ev.done);
        if (!mode.empty()) std::printf("%s## %s\n\n", &mode == &modes.front() ? "" : "\n", mode.c_str());
        std::printf("%s", rl::write_evaluation(out, ev, es, o->problems, o->threads).c_str());
      }
      if (g_eval_stop.load() || (root && ev.done < ev.total)) return 130;  // the next mode is not started
    }
    stop_signals.restore();
    return 0;
  };
}

const CommandRegistration kEvaluateCommand{{"evaluate", register_evaluate,
                                       "Compare top, heuristic and the learned policy on problem sets", 50, true}};
}  // namespace atrs::apps
