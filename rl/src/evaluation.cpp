#include "atrs/rl/evaluation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/solver/json_io.hpp"

namespace atrs::rl {

namespace {

/// The policy with its inflation head forced to "no inflation" (ablation).
class NoInflation final : public Policy {
 public:
  explicit NoInflation(Policy& inner) : inner_(inner) {}
  std::vector<Action> act(const std::vector<Observation>& obs) override {
    auto a = inner_.act(obs);
    for (auto& x : a) x[3] = -1.0f;
    return a;
  }

 private:
  Policy& inner_;
};

bool learned(const std::string& m) { return m == "atrs" || m == "atrs-noinflation"; }

nlohmann::json to_json(const EvaluationRun& r) {
  return {{"group", r.group},   {"file", r.file},         {"index", r.index},       {"success", r.success},
          {"iterations", r.iterations}, {"segments", r.segments}, {"splits", r.splits}, {"time_ms", r.time_ms},
          {"inference_ms", r.inference_ms}, {"refinements", r.refinements}, {"refine_ms", r.refine_ms},
          {"energy", r.energy}, {"duration", r.duration}};
}

EvaluationRun run_from_json(const nlohmann::json& j) {
  EvaluationRun r;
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

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

/// One method's runs (`runs`) and which of them are of instances every method of the evaluation
/// solved (`all_solved`, same length): the three numbers per measure that show where a gain comes
/// from (the mean with failures at their cap and time, the mean over the instances every method
/// solves, the median), the success rate, and energy and duration over the successful runs.
nlohmann::json summarize(const std::vector<const EvaluationRun*>& runs, const std::vector<bool>& all_solved) {
  nlohmann::json j;
  const auto n = static_cast<double>(runs.size());
  int ok = 0, n_all = 0;
  double its = 0, time = 0, inf = 0, energy = 0, duration = 0, its_all = 0, time_all = 0;
  std::vector<double> all_its, all_time;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const EvaluationRun* r = runs[k];
    all_its.push_back(r->iterations);
    all_time.push_back(r->time_ms);
    its += r->iterations;
    time += r->time_ms;
    inf += r->inference_ms;
    if (r->success) {
      ++ok;
      energy += r->energy;
      duration += r->duration;
    }
    if (all_solved[k]) {
      ++n_all;
      its_all += r->iterations;
      time_all += r->time_ms;
    }
  }
  auto mean_or_null = [](double sum, int count) {
    return count > 0 ? nlohmann::json(sum / count) : nlohmann::json(nullptr);
  };
  j["count"] = runs.size();
  j["success_rate"] = n > 0 ? ok / n : 0.0;
  j["iterations_mean"] = n > 0 ? its / n : 0.0;
  j["iterations_median"] = median_of(all_its);
  j["all_solved_count"] = n_all;
  j["iterations_mean_all_solved"] = mean_or_null(its_all, n_all);
  j["time_ms_mean"] = n > 0 ? time / n : 0.0;
  j["time_ms_median"] = median_of(all_time);
  j["time_ms_mean_all_solved"] = mean_or_null(time_all, n_all);
  j["inference_ms_mean"] = n > 0 ? inf / n : 0.0;
  j["energy_mean"] = mean_or_null(energy, ok);
  j["duration_mean"] = mean_or_null(duration, ok);
  return j;
}

// Run j of the evaluation with the given copy of the learned policy (its counters give the run's
// inference time), appending its convergence rows to `trace` if it is the traced item.
EvaluationRun run_one(const std::vector<EvaluationItem>& items, const EvaluationSettings& s, int j,
                      TorchScriptPolicy* pol, std::string& trace) {
  const std::size_t item = static_cast<std::size_t>(j) / s.methods.size();
  const std::string& m = s.methods[static_cast<std::size_t>(j) % s.methods.size()];
  const EvaluationItem& it = items[item];
  const std::unique_ptr<Policy> builtin = make_builtin_policy(m, s.rule);  // top, heuristic, rule
  std::unique_ptr<NoInflation> noinf;
  Policy* policy = builtin.get();
  if (m == "atrs") policy = pol;
  if (m == "atrs-noinflation") policy = (noinf = std::make_unique<NoInflation>(*pol)).get();
  const double inf0 = pol ? pol->inference_time() : 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  EnvSettings env = s.env;
  if (m == "atrs" || m == "atrs-noinflation") {
    env.min_time_tightness = s.policy_min_time_tightness;
    env.split_if_infeasible = s.policy_split_if_infeasible;
  }
  ResplitEnv e(it.problem, 0, env);
  std::function<void(const ResplitEnv&)> record;
  if (static_cast<int>(item) == s.trace_instance)
    record = [&](const ResplitEnv& env_now) {
      char row[200];
      std::snprintf(row, sizeof row, "%s,%d,%.6e,%.6e,%d\n", m.c_str(), env_now.iterations(),
                    std::pow(10.0, env_now.observations().front()[kObsLogMaxEps]), env_now.solver().info().primal_residual,
                    env_now.num_segments());
      trace += row;
    };
  const EpisodeResult r = run_episode(e, *policy, record);
  EvaluationRun run;
  run.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  run.group = group_of(it.problem);
  run.file = it.file;
  run.index = it.index;
  run.success = r.success;
  run.iterations = r.iterations;
  run.segments = r.segments;
  run.splits = r.splits;
  run.inference_ms = pol && learned(m) ? 1e3 * (pol->inference_time() - inf0) : 0.0;
  run.refinements = e.solver().info().refinements;
  run.refine_ms = 1e3 * e.solver().info().refine_time;
  run.energy = r.energy;
  run.duration = e.solver().trajectory().total_duration();
  return run;
}

// Rank 0 receives every rank's runs and traces (and throws if a rank failed).
void gather(Evaluation& ev, dist::Comm& comm, const std::string& rank_error, bool* is_root) {
  nlohmann::json mine;
  if (!rank_error.empty()) mine["error"] = rank_error;
  mine["runs"] = nlohmann::json::array();
  for (int j = 0; j < ev.total; ++j)
    if (ev.runs[static_cast<std::size_t>(j)])
      mine["runs"].push_back({{"j", j}, {"run", to_json(*ev.runs[static_cast<std::size_t>(j)])},
                              {"trace", ev.traces[static_cast<std::size_t>(j)]}});
  const auto shares = comm.gather(mine.dump());
  if (comm.rank() != 0) {
    *is_root = false;
    return;
  }
  ev.done = 0;
  for (int r = 0; r < comm.size(); ++r) {
    const auto share = nlohmann::json::parse(shares[static_cast<std::size_t>(r)]);
    if (share.contains("error"))
      throw std::runtime_error("evaluate: rank " + std::to_string(r) + " of " + std::to_string(comm.size()) +
                               " failed (" + share["error"].get<std::string>() + "); no results written");
    for (const auto& x : share["runs"]) {
      const auto j = x["j"].get<std::size_t>();
      ev.runs[j] = run_from_json(x["run"]);
      ev.traces[j] = x["trace"].get<std::string>();
      ++ev.done;
    }
  }
}

}  // namespace

const std::vector<std::string>& evaluation_methods() {
  static const std::vector<std::string> m = [] {
    std::vector<std::string> out{"top"};
    for (const BuiltinPolicy& p : builtin_policies())
      if (p.name != "none") out.push_back(p.name);
    out.insert(out.end(), {"atrs", "atrs-noinflation"});
    return out;
  }();
  return m;
}

void check_evaluation_method(const std::string& method, const std::string& field) {
  const std::vector<std::string>& known = evaluation_methods();
  if (std::find(known.begin(), known.end(), method) != known.end()) return;
  std::string list;
  for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
  throw std::invalid_argument(field + ": unknown method '" + method + "' (" + list + ")");
}

CadmmSettings solver_in_mode(CadmmSettings solver, const std::string& mode, const std::string& field) {
  if (mode == "admm")
    solver.stop.polish = false;
  else if (mode == "polished")
    solver.stop.polish = true;
  else
    throw std::invalid_argument(field + ": unknown solver mode '" + mode + "' (admm, polished)");
  return solver;
}

void EvaluationSettings::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument(f + ": " + why); };
  if (methods.empty()) bad("methods", "no method given");
  bool needs_policy = false;
  for (const auto& m : methods) {
    check_evaluation_method(m, "methods");
    needs_policy |= learned(m);
  }
  if (needs_policy && policy.empty()) bad("policy", "required by the atrs methods");
  if (jobs < 1) bad("jobs", "must be >= 1");
  if (trace_instance < -1) bad("trace_instance", "must be >= 0, or -1 for none");
  if (!(policy_min_time_tightness >= 0 && policy_min_time_tightness <= 4))
    bad("policy_min_time_tightness", "must be in [0, 4]");
  env.validate();
  rule.validate();
}

Evaluation evaluate(const std::vector<EvaluationItem>& items, const EvaluationSettings& s,
                    const std::atomic<bool>& stop, const std::function<void(int, int)>& progress, bool* is_root) {
  s.validate();
  bool root = true;
  if (!is_root) is_root = &root;
  *is_root = true;
  Evaluation ev;
  ev.methods = s.methods;
  ev.total = static_cast<int>(items.size() * s.methods.size());
  ev.runs.resize(static_cast<std::size_t>(ev.total));
  ev.traces.resize(static_cast<std::size_t>(ev.total));
  dist::Comm& comm = dist::Comm::world();
  ev.ranks = comm.size();
  const bool needs_policy =
      std::any_of(s.methods.begin(), s.methods.end(), [](const std::string& m) { return learned(m); });
  int mine_total = 0;
  for (int j = 0; j < ev.total; ++j) mine_total += dist::owns(j, comm) ? 1 : 0;
  // Workers take the next run of this rank until none is left, an error or a stop. One job runs
  // on this thread, in order.
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::mutex mu;  // the first error and the progress count
  std::exception_ptr first_error;
  auto worker = [&](TorchScriptPolicy* pol) {
    set_network_threads(1);  // per thread in LibTorch
    for (int j; !stop.load() && !failed.load() && (j = next.fetch_add(1)) < ev.total;) {
      if (!dist::owns(j, comm)) continue;
      try {
        ev.runs[static_cast<std::size_t>(j)] = run_one(items, s, j, pol, ev.traces[static_cast<std::size_t>(j)]);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mu);
        if (!first_error) first_error = std::current_exception();
        failed.store(true);  // the others stop at their next run
        return;
      }
      const std::lock_guard<std::mutex> lock(mu);
      ++ev.done;
      if (comm.rank() == 0 && progress) progress(ev.done, mine_total);
    }
  };
  std::string rank_error;
  try {
    if (comm.distributed()) dist::fault_point("evaluate");
    std::vector<std::unique_ptr<TorchScriptPolicy>> policies;  // one per job
    const int jobs = std::max(1, std::min(s.jobs, mine_total));
    if (needs_policy) {
      set_network_threads(1);
      for (int k = 0; k < jobs; ++k) policies.push_back(std::make_unique<TorchScriptPolicy>(s.policy, s.policy_evaluation));
      ev.policy_evaluation = policies.front()->direct() ? "direct" : "torchscript";
    }
    auto policy_of = [&](int k) { return policies.empty() ? nullptr : policies[static_cast<std::size_t>(k)].get(); };
    std::vector<std::thread> pool;
    for (int k = 1; k < jobs; ++k) pool.emplace_back(worker, policy_of(k));
    worker(policy_of(0));
    for (auto& t : pool) t.join();
    if (first_error) std::rethrow_exception(first_error);
  } catch (const std::exception& e) {
    if (!comm.distributed()) throw;
    rank_error = e.what();
  }
  if (comm.distributed()) gather(ev, comm, rank_error, is_root);
  return ev;
}

std::string write_evaluation(const std::string& dir, const Evaluation& e, const EvaluationSettings& s,
                             const std::vector<std::string>& problems, int solver_threads) {
  // Runs per method in item order, and the items every method solved (all runs made, all successful).
  const std::size_t nm = e.methods.size();
  const std::size_t items = nm > 0 ? e.runs.size() / nm : 0;
  std::vector<bool> solved_by_all(items, true);
  std::map<std::string, std::vector<const EvaluationRun*>> runs;
  std::map<std::string, std::vector<bool>> all_solved;
  std::ostringstream trace;
  trace << "method,iteration,max_eps,primal_residual,segments\n";
  for (std::size_t j = 0; j < e.runs.size(); ++j) {
    const auto& r = e.runs[j];
    if (!r || !r->success) solved_by_all[j / nm] = false;
    trace << e.traces[j];
  }
  for (std::size_t j = 0; j < e.runs.size(); ++j)
    if (const auto& r = e.runs[j]) {
      runs[e.methods[j % nm]].push_back(&*r);
      all_solved[e.methods[j % nm]].push_back(solved_by_all[j / nm]);
    }
  nlohmann::json res;
  res["format"] = "atrs-evaluation/1";
  res["note"] =
      "iterations_mean/_median and time_ms_mean/_median are over all runs (a failure counts with its iteration "
      "cap and its time); *_all_solved over the all_solved_count instances every method of this evaluation "
      "solves (null when none); energy_mean and duration_mean over successful runs only (null when none)";
  res["problems"] = problems;
  res["policy"] = s.policy;
  res["policy_min_time_tightness"] = s.policy_min_time_tightness;
  res["policy_split_if_infeasible"] = s.policy_split_if_infeasible;
  // How the policy ran: "direct" only when the file allowed it (TorchScriptPolicy::direct).
  if (!e.policy_evaluation.empty()) res["policy_evaluation"] = e.policy_evaluation;
  res["solver_threads"] = solver_threads;
  res["jobs"] = s.jobs;
  res["ranks"] = e.ranks;
  res["complete"] = e.done == e.total;
  res["runs"] = e.done;
  res["solver"] = nlohmann::json::parse(settings_to_json(s.env.solver));
  std::vector<std::string> groups;
  for (const auto& m : e.methods) {
    std::map<std::string, std::vector<const EvaluationRun*>> by_group;
    std::map<std::string, std::vector<bool>> solved_of_group;
    for (std::size_t k = 0; k < runs[m].size(); ++k) {
      by_group[runs[m][k]->group].push_back(runs[m][k]);
      solved_of_group[runs[m][k]->group].push_back(all_solved[m][k]);
    }
    res["methods"][m]["overall"] = summarize(runs[m], all_solved[m]);
    for (const auto& [g, v] : by_group) {
      res["methods"][m]["groups"][g] = summarize(v, solved_of_group[g]);
      if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
    }
  }
  namespace fs = std::filesystem;
  write_text_file((fs::path(dir) / "results.json").string(), res.dump(2) + "\n");
  std::ostringstream csv;
  csv << "method,file,index,group,success,iterations,time_ms,inference_ms,refine_ms,energy,duration,refinements,"
         "segments,splits\n";
  for (const auto& m : e.methods)
    for (const EvaluationRun* rp : runs[m]) {
      const EvaluationRun& r = *rp;
      char row[512];
      std::snprintf(row, sizeof row, "%s,%s,%d,%s,%d,%d,%.4f,%.4f,%.4f,%.8g,%.6f,%d,%d,%d\n", m.c_str(), r.file.c_str(),
                    r.index, r.group.c_str(), r.success ? 1 : 0, r.iterations, r.time_ms, r.inference_ms, r.refine_ms,
                    r.energy, r.duration, r.refinements, r.segments, r.splits);
      csv << row;
    }
  write_text_file((fs::path(dir) / "instances.csv").string(), csv.str());
  write_text_file((fs::path(dir) / "convergence.csv").string(), trace.str());
  std::ostringstream md;
  md << "| setting |";
  for (const auto& m : e.methods)
    md << ' ' << m << " Iter. | all solved | median | Time (ms) | all solved | median | Cost | SR |";
  md << "\n|---|";
  for (std::size_t k = 0; k < e.methods.size(); ++k) md << "---|---|---|---|---|---|---|---|";
  md << '\n';
  std::sort(groups.begin(), groups.end());
  groups.push_back("overall");
  auto number = [](const nlohmann::json& v) { return v.is_null() ? NAN : v.get<double>(); };
  for (const auto& g : groups) {
    md << "| " << g << " |";
    for (const auto& m : e.methods) {
      const auto& sm = g == "overall" ? res["methods"][m]["overall"] : res["methods"][m]["groups"][g];
      char cell[300];
      std::snprintf(cell, sizeof cell, " %.0f | %.0f | %.0f | %.2f | %.2f | %.2f | %.3f | %.2f |",
                    number(sm["iterations_mean"]), number(sm["iterations_mean_all_solved"]),
                    number(sm["iterations_median"]), number(sm["time_ms_mean"]),
                    number(sm["time_ms_mean_all_solved"]), number(sm["time_ms_median"]), number(sm["energy_mean"]),
                    number(sm["success_rate"]));
      md << cell;
    }
    md << '\n';
  }
  md << "\nIter. and Time (inference included): the mean over all runs (a failure at its cap and its time), the mean "
        "over the instances every method solves (all solved), the median over all runs; Cost = mean energy of the "
        "successful runs; SR = success rate.\n";
  write_text_file((fs::path(dir) / "table.md").string(), md.str());
  return md.str();
}

}  // namespace atrs::rl
