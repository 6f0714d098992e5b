// atrs evaluate: every method on every instance of one or more problem sets, same solver settings,
// same decision cadence and budget; results.json (per method, per group and overall),
// instances.csv (one row per method x instance) and table.md (the paper's Table II layout).
//
// Methods: top (fixed structure), heuristic (largest residual, 0.5 / 0.5, no inflation), atrs
// (the TorchScript policy), atrs-noinflation (the same policy with its inflation head forced to
// 0: the ablation), rule (the fixed rule rl::RulePolicy of the config's demo.rule, by default:
// split the segment of highest energy density at its midpoint with full inflation while
// N < N_max; the trainer's demonstration teacher, so ATRS can be compared with the rule it
// started from). Instances run one after another on one solver thread by default, so that wall
// times compare like with like; the policy runs on one thread, through BLAS directly
// (--policy-evaluation, rl::PolicyEvaluation). --jobs J makes J runs at once, each on its own
// thread with its own copy of the policy: the results are the same, the wall time of the whole
// evaluation shorter.
//
// Under mpirun the (instance, method) runs are dealt round robin to the ranks; rank 0 gathers
// them and writes the same files as one process would (wall times aside; results.json records
// `ranks`). A rank that fails makes rank 0 report it and write nothing.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"
#include "progress.hpp"

namespace atrs::apps {

namespace {

std::atomic<bool> g_eval_stop{false};
extern "C" void on_eval_sigint(int) { g_eval_stop.store(true); }

struct EvaluateOptions {
  std::vector<std::string> problems;
  std::string methods = "top,heuristic,atrs";
  std::string policy;
  std::string config;
  std::string solver;
  bool policy_solver = false;
  std::string policy_evaluation = "direct";
  std::string out;
  int threads = 1;
  int jobs = 1;
  int limit = 0;
  int trace_instance = 0;
};

/// The policy with its inflation head forced to "no inflation" (ablation).
class NoInflation final : public rl::Policy {
 public:
  explicit NoInflation(rl::Policy& inner) : inner_(inner) {}
  std::vector<rl::Action> act(const std::vector<rl::Observation>& obs) override {
    auto a = inner_.act(obs);
    for (auto& x : a) x[3] = -1.0f;
    return a;
  }

 private:
  rl::Policy& inner_;
};

struct Run {
  std::string group;
  std::string file;
  int index = 0;
  bool success = false;
  int iterations = 0, segments = 0, splits = 0, refinements = 0;
  double time_ms = 0, inference_ms = 0, refine_ms = 0, energy = 0, duration = 0;
};

nlohmann::json to_json(const Run& r) {
  return {{"group", r.group},   {"file", r.file},         {"index", r.index},       {"success", r.success},
          {"iterations", r.iterations}, {"segments", r.segments}, {"splits", r.splits}, {"time_ms", r.time_ms},
          {"inference_ms", r.inference_ms}, {"refinements", r.refinements}, {"refine_ms", r.refine_ms},
          {"energy", r.energy}, {"duration", r.duration}};
}

Run run_from_json(const nlohmann::json& j) {
  Run r;
  r.group = j.at("group").get<std::string>();
  r.file = j.at("file").get<std::string>();
  r.index = j.at("index").get<int>();
  r.success = j.at("success").get<bool>();
  r.iterations = j.at("iterations").get<int>();
  r.segments = j.at("segments").get<int>();
  r.splits = j.at("splits").get<int>();
  r.time_ms = j.at("time_ms").get<double>();
  r.inference_ms = j.at("inference_ms").get<double>();
  r.refinements = j.at("refinements").get<int>();
  r.refine_ms = j.at("refine_ms").get<double>();
  r.energy = j.at("energy").get<double>();
  r.duration = j.at("duration").get<double>();
  return r;
}

std::string group_of(const Problem& pb) {
  try {
    const auto m = nlohmann::json::parse(pb.meta);
    std::ostringstream g;
    const auto& map = m.at("map");
    g << map.value("kind", std::string("unknown"));
    if (map.contains("density") && map.value("kind", std::string()) == "perlin") g << '/' << map["density"].get<double>();
    g << '/' << m.value("length_class", std::string("unknown"));
    return g.str();
  } catch (const std::exception&) {
    return "unknown";
  }
}

nlohmann::json summarize(const std::vector<const Run*>& runs) {
  nlohmann::json j;
  const auto n = static_cast<double>(runs.size());
  int ok = 0;
  double its = 0, time = 0, inf = 0, energy = 0, duration = 0;
  std::vector<int> all_its;
  for (const Run* r : runs) {
    all_its.push_back(r->iterations);
    its += r->iterations;
    time += r->time_ms;
    inf += r->inference_ms;
    if (r->success) {
      ++ok;
      energy += r->energy;
      duration += r->duration;
    }
  }
  std::sort(all_its.begin(), all_its.end());
  const double median = all_its.empty() ? 0.0
                        : all_its.size() % 2 ? all_its[all_its.size() / 2]
                                             : 0.5 * (all_its[all_its.size() / 2 - 1] + all_its[all_its.size() / 2]);
  j["count"] = runs.size();
  j["success_rate"] = n > 0 ? ok / n : 0.0;
  j["iterations_mean"] = n > 0 ? its / n : 0.0;
  j["iterations_median"] = median;
  j["time_ms_mean"] = n > 0 ? time / n : 0.0;
  j["inference_ms_mean"] = n > 0 ? inf / n : 0.0;
  j["energy_mean"] = ok > 0 ? nlohmann::json(energy / ok) : nlohmann::json(nullptr);
  j["duration_mean"] = ok > 0 ? nlohmann::json(duration / ok) : nlohmann::json(nullptr);
  return j;
}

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
  app.add_flag("--policy-solver", o->policy_solver,
               "Every method runs with the solver settings the policy was trained with (recorded by atrs export)");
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
    std::vector<std::string> methods;
    {
      std::stringstream ss(o->methods);
      std::string m;
      while (std::getline(ss, m, ','))
        if (!m.empty()) methods.push_back(m);
    }
    bool needs_policy = false;
    for (const auto& m : methods) {
      if (m != "top" && m != "heuristic" && m != "rule" && m != "atrs" && m != "atrs-noinflation")
        throw std::invalid_argument("--methods: unknown method '" + m + "' (top, heuristic, rule, atrs, atrs-noinflation)");
      needs_policy |= m == "atrs" || m == "atrs-noinflation";
    }
    if (methods.empty()) throw std::invalid_argument("--methods: no method given");
    if (needs_policy && o->policy.empty()) throw std::invalid_argument("--policy: required by the atrs methods");
    check_writable_directory(o->out, "--out");  // before any work
    rl::TrainSettings ts = o->config.empty() ? rl::TrainSettings{} : rl::load_train_settings(o->config);
    rl::EnvSettings env = ts.env;
    if (!o->solver.empty()) env.solver = load_settings(o->solver);
    if (o->policy_solver && !o->solver.empty()) throw std::invalid_argument("--policy-solver: not with --solver");
    if (o->policy_solver && !needs_policy) throw std::invalid_argument("--policy-solver: needs an atrs method and --policy");
    const rl::PolicyEvaluation how =
        o->policy_evaluation == "torchscript" ? rl::PolicyEvaluation::torchscript : rl::PolicyEvaluation::direct;
    std::unique_ptr<rl::TorchScriptPolicy> learned;
    if (needs_policy) {
      rl::set_network_threads(1);
      learned = std::make_unique<rl::TorchScriptPolicy>(o->policy, how);
      // The solver settings the policy was trained with: its observations depend on them.
      const std::optional<CadmmSettings> trained_solver = learned->training_solver();
      if (o->policy_solver) {
        if (!trained_solver)
          throw std::invalid_argument("--policy-solver: " + o->policy +
                                      " records no training solver settings (exported before they were recorded)");
        env.solver = *trained_solver;
      } else if (trained_solver && dist::Comm::world().rank() == 0) {
        const nlohmann::json trained = nlohmann::json::parse(settings_to_json(*trained_solver));
        const nlohmann::json used = nlohmann::json::parse(settings_to_json(env.solver));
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
    env.solver.num_threads = o->threads;

    struct Item {
      Problem problem;
      std::string file;
      int index;
    };
    std::vector<Item> items;
    for (const auto& f : o->problems) {
      auto set = load_problem_set(f);
      if (o->limit > 0 && static_cast<int>(set.size()) > o->limit) set.resize(static_cast<std::size_t>(o->limit));
      for (std::size_t i = 0; i < set.size(); ++i) items.push_back({std::move(set[i]), f, static_cast<int>(i)});
    }

    // Run j = item * methods + method; in a distributed run rank j % ranks makes it.
    dist::Comm& comm = dist::Comm::world();
    const int total = static_cast<int>(items.size() * methods.size());
    std::vector<std::optional<Run>> made(static_cast<std::size_t>(total));
    std::vector<std::string> traces(static_cast<std::size_t>(total));  // convergence.csv rows of run j
    int done = 0, mine_total = 0;
    for (int j = 0; j < total; ++j) mine_total += dist::owns(j, comm) ? 1 : 0;
    g_eval_stop.store(false);
    StopSignals stop_signals(on_eval_sigint);
    if (comm.rank() == 0)
      std::fprintf(stderr, "evaluate: %zu instances x %zu methods%s\n", items.size(), methods.size(),
                   comm.distributed() ? (" on " + std::to_string(comm.size()) + " ranks").c_str() : "");
    // Run j with the given copy of the learned policy (its counters give the run's inference time).
    auto run_one = [&](int j, rl::TorchScriptPolicy* pol) {
      const std::size_t item = static_cast<std::size_t>(j) / methods.size();
      const std::string& m = methods[static_cast<std::size_t>(j) % methods.size()];
      const Item& it = items[item];
      rl::NonePolicy none;
      rl::HeuristicPolicy heuristic;
      rl::RulePolicy rule(ts.demo.rule);
      std::unique_ptr<NoInflation> noinf;
      rl::Policy* policy = &none;
      if (m == "heuristic") policy = &heuristic;
      if (m == "rule") policy = &rule;
      if (m == "atrs") policy = pol;
      if (m == "atrs-noinflation") policy = (noinf = std::make_unique<NoInflation>(*pol)).get();
      const double inf0 = pol ? pol->inference_time() : 0.0;
      const auto t0 = std::chrono::steady_clock::now();
      rl::ResplitEnv e(it.problem, 0, env);
      std::function<void(const rl::ResplitEnv&)> record;
      std::string& trace = traces[static_cast<std::size_t>(j)];
      if (static_cast<int>(item) == o->trace_instance)
        record = [&](const rl::ResplitEnv& env_now) {
          char row[200];
          std::snprintf(row, sizeof row, "%s,%d,%.6e,%.6e,%d\n", m.c_str(), env_now.iterations(),
                        std::pow(10.0, env_now.observations().front()[rl::kObsLogMaxEps]), env_now.solver().info().primal_residual,
                        env_now.num_segments());
          trace += row;
        };
      const rl::EpisodeResult r = rl::run_episode(e, *policy, record);
      const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      Run run;
      run.group = group_of(it.problem);
      run.file = it.file;
      run.index = it.index;
      run.success = r.success;
      run.iterations = r.iterations;
      run.segments = r.segments;
      run.splits = r.splits;
      run.time_ms = wall;
      run.inference_ms = pol && m.rfind("atrs", 0) == 0 ? 1e3 * (pol->inference_time() - inf0) : 0.0;
      run.refinements = e.solver().info().refinements;
      run.refine_ms = 1e3 * e.solver().info().refine_time;
      run.energy = r.energy;
      run.duration = e.solver().trajectory().total_duration();
      return run;
    };
    // Workers take the next run of this rank until none is left, an error or a stop. One job runs
    // on this thread, in order.
    std::atomic<int> next{0};
    std::mutex mu;  // the first error and the progress bar
    std::exception_ptr first_error;
    auto worker = [&](rl::TorchScriptPolicy* pol) {
      rl::set_network_threads(1);  // per thread in LibTorch
      for (int j; !g_eval_stop.load() && (j = next.fetch_add(1)) < total;) {
        if (!dist::owns(j, comm)) continue;
        try {
          made[static_cast<std::size_t>(j)] = run_one(j, pol);
        } catch (...) {
          const std::lock_guard<std::mutex> lock(mu);
          if (!first_error) first_error = std::current_exception();
          g_eval_stop.store(true);  // the others stop at their next run
          return;
        }
        const std::lock_guard<std::mutex> lock(mu);
        ++done;
        if (comm.rank() == 0) progress_bar(done, mine_total);
      }
    };
    std::string rank_error;
    try {
      if (comm.distributed()) dist::fault_point("evaluate");
      const int jobs = std::max(1, std::min(o->jobs, mine_total));
      std::vector<std::unique_ptr<rl::TorchScriptPolicy>> copies;  // one per extra job
      for (int k = 1; k < jobs && learned; ++k) copies.push_back(std::make_unique<rl::TorchScriptPolicy>(o->policy, how));
      std::vector<std::thread> pool;
      for (int k = 1; k < jobs; ++k) pool.emplace_back(worker, learned ? copies[static_cast<std::size_t>(k - 1)].get() : nullptr);
      worker(learned.get());
      for (auto& t : pool) t.join();
      if (first_error) {
        g_eval_stop.store(false);  // an error, not an interruption
        std::rethrow_exception(first_error);
      }
    } catch (const std::exception& e) {
      if (!comm.distributed()) throw;
      rank_error = e.what();
    }
    stop_signals.restore();
    if (comm.distributed()) {
      // Every rank's runs (and its error, if any) to rank 0.
      nlohmann::json mine;
      if (!rank_error.empty()) mine["error"] = rank_error;
      mine["runs"] = nlohmann::json::array();
      for (int j = 0; j < total; ++j)
        if (made[static_cast<std::size_t>(j)])
          mine["runs"].push_back({{"j", j}, {"run", to_json(*made[static_cast<std::size_t>(j)])},
                                  {"trace", traces[static_cast<std::size_t>(j)]}});
      const auto shares = comm.gather(mine.dump());
      if (comm.rank() != 0) return 0;
      done = 0;
      for (int r = 0; r < comm.size(); ++r) {
        const auto share = nlohmann::json::parse(shares[static_cast<std::size_t>(r)]);
        if (share.contains("error"))
          throw std::runtime_error("evaluate: rank " + std::to_string(r) + " of " + std::to_string(comm.size()) +
                                   " failed (" + share["error"].get<std::string>() + "); no results written");
        for (const auto& x : share["runs"]) {
          const auto j = x["j"].get<std::size_t>();
          made[j] = run_from_json(x["run"]);
          traces[j] = x["trace"].get<std::string>();
          ++done;
        }
      }
    }
    if (done < total) std::fprintf(stderr, "\nevaluate: interrupted, writing the %d runs done\n", done);
    std::map<std::string, std::vector<Run>> runs;
    std::ostringstream trace;
    trace << "method,iteration,max_eps,primal_residual,segments\n";
    for (int j = 0; j < total; ++j) {
      if (made[static_cast<std::size_t>(j)])
        runs[methods[static_cast<std::size_t>(j) % methods.size()]].push_back(*made[static_cast<std::size_t>(j)]);
      trace << traces[static_cast<std::size_t>(j)];
    }

    nlohmann::json res;
    res["format"] = "atrs-evaluation/1";
    res["note"] =
        "iterations_* and time_ms_mean are over all runs (a failure counts with its iteration cap and its time); "
        "energy_mean and duration_mean are over successful runs only (null when none)";
    res["problems"] = o->problems;
    res["policy"] = o->policy;
    // How the policy ran: "direct" only when the file allowed it (TorchScriptPolicy::direct).
    if (learned) res["policy_evaluation"] = learned->direct() ? "direct" : "torchscript";
    res["solver_threads"] = o->threads;
    res["jobs"] = o->jobs;
    res["ranks"] = comm.size();
    res["complete"] = done == total;
    res["runs"] = done;
    res["solver"] = nlohmann::json::parse(settings_to_json(env.solver));
    std::vector<std::string> groups;
    for (const auto& m : methods) {
      std::vector<const Run*> all;
      std::map<std::string, std::vector<const Run*>> by_group;
      for (const Run& r : runs[m]) {
        all.push_back(&r);
        by_group[r.group].push_back(&r);
      }
      res["methods"][m]["overall"] = summarize(all);
      for (const auto& [g, v] : by_group) {
        res["methods"][m]["groups"][g] = summarize(v);
        if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
      }
    }
    namespace fs = std::filesystem;
    write_text_file((fs::path(o->out) / "results.json").string(), res.dump(2) + "\n");
    std::ostringstream csv;
    csv << "method,file,index,group,success,iterations,time_ms,inference_ms,refine_ms,energy,duration,refinements,"
           "segments,splits\n";
    for (const auto& m : methods)
      for (const Run& r : runs[m]) {
        char row[512];
        std::snprintf(row, sizeof row, "%s,%s,%d,%s,%d,%d,%.4f,%.4f,%.4f,%.8g,%.6f,%d,%d,%d\n", m.c_str(), r.file.c_str(),
                      r.index, r.group.c_str(), r.success ? 1 : 0, r.iterations, r.time_ms, r.inference_ms, r.refine_ms,
                      r.energy, r.duration, r.refinements, r.segments, r.splits);
        csv << row;
      }
    write_text_file((fs::path(o->out) / "instances.csv").string(), csv.str());
    write_text_file((fs::path(o->out) / "convergence.csv").string(), trace.str());
    std::ostringstream md;
    md << "| setting |";
    for (const auto& m : methods) md << ' ' << m << " Iter. | Time (ms) | Cost | SR |";
    md << "\n|---|";
    for (std::size_t k = 0; k < methods.size(); ++k) md << "---|---|---|---|";
    md << '\n';
    std::sort(groups.begin(), groups.end());
    groups.push_back("overall");
    for (const auto& g : groups) {
      md << "| " << g << " |";
      for (const auto& m : methods) {
        const auto& s = g == "overall" ? res["methods"][m]["overall"] : res["methods"][m]["groups"][g];
        char cell[200];
        const double energy = s["energy_mean"].is_null() ? NAN : s["energy_mean"].get<double>();
        std::snprintf(cell, sizeof cell, " %.0f | %.1f | %.3f | %.2f |", s["iterations_mean"].get<double>(),
                      s["time_ms_mean"].get<double>(), energy, s["success_rate"].get<double>());
        md << cell;
      }
      md << '\n';
    }
    md << "\nIter. and Time: means over all runs (failures at the cap); Cost = mean energy of the successful runs; "
          "SR = success rate.\n";
    write_text_file((fs::path(o->out) / "table.md").string(), md.str());
    std::printf("%s", md.str().c_str());
    return done < total ? 130 : 0;
  };
}

}  // namespace atrs::apps
