// Policy comparison for bin clearing (clear_bench.h).
#include "tangle/picking/clear_bench.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <mutex>
#include <sstream>

namespace tangle {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

std::string Fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

std::vector<ClearBenchRow> RunClearBench(const ClearBenchOptions& o,
                                         const std::function<void(int, int)>& progress) {
  struct Job {
    std::size_t spec, policy, pipeline, motion;
    int seed;
  };
  std::vector<Job> jobs;
  for (std::size_t s = 0; s < o.specs.size(); ++s) {
    for (std::size_t po = 0; po < o.policies.size(); ++po) {
      for (std::size_t pi = 0; pi < o.pipelines.size(); ++pi) {
        for (std::size_t m = 0; m < o.motions.size(); ++m) {
          for (int k = 0; k < o.seeds; ++k) jobs.push_back({s, po, pi, m, k});
        }
      }
    }
  }
  for (const auto& policy : o.policies) {
    ClearOptions c;
    c.policy = policy;
    c.gripper = o.gripper;
    c.Validate();
  }
  std::vector<LiftMotion> motions;
  for (const auto& motion : o.motions) motions.push_back(ParseLiftMotion(motion, "--motions"));
  for (const auto& pipeline : o.pipelines) {
    ClearOptions c;
    c.pipeline = pipeline;
    c.Validate();
  }
  std::vector<ClearResult> results(jobs.size());
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  tbb::parallel_for(std::size_t{0}, jobs.size(), [&](std::size_t j) {
    const Job& job = jobs[j];
    SceneSpec spec = o.specs[job.spec];
    spec.seed = o.base_seed + static_cast<std::uint64_t>(job.seed);
    ClearOptions c;
    c.policy = o.policies[job.policy];
    c.pipeline = o.pipelines[job.pipeline];
    c.gripper = o.gripper;
    c.pick.motion = motions[job.motion];
    results[j] = RunClearing(spec, c);
    const int d = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(d, static_cast<int>(jobs.size()));
    }
  });
  std::vector<ClearBenchRow> rows;
  for (std::size_t s = 0; s < o.specs.size(); ++s) {
    for (std::size_t po = 0; po < o.policies.size(); ++po) {
      for (std::size_t pi = 0; pi < o.pipelines.size(); ++pi) {
        for (std::size_t m = 0; m < o.motions.size(); ++m) {
          ClearBenchRow row;
          row.spec = o.specs[s].name;
          row.policy = o.policies[po];
          row.pipeline = o.pipelines[pi];
          row.motion = o.motions[m];
          std::vector<double> cycles, clearings;
          for (std::size_t j = 0; j < jobs.size(); ++j) {
            if (jobs[j].spec != s || jobs[j].policy != po || jobs[j].pipeline != pi ||
                jobs[j].motion != m)
              continue;
            const ClearResult& r = results[j];
            ++row.bins;
            row.tubes += r.tube_count;
            row.picks += r.picks;
            row.successful_picks += r.successful_picks;
            row.entangled_picks += r.entangled_picks;
            row.dropped_picks += r.dropped_picks;
            row.missed_picks += r.missed_picks;
            row.wrong_tube_picks += r.wrong_tube_picks;
            row.no_grasp_picks += r.no_grasp_picks;
            row.disturbing_successes += r.disturbing_successes;
            row.tubes_removed += r.tubes_removed;
            row.cleared_bins += r.cleared;
            for (const auto& p : r.rows) cycles.push_back(p.times.cycle_s);
            clearings.push_back(r.total_s);
          }
          row.success_rate =
              row.picks > 0 ? static_cast<double>(row.successful_picks) / row.picks : 0.0;
          row.entangled_rate =
              row.picks > 0 ? static_cast<double>(row.entangled_picks) / row.picks : 0.0;
          row.picks_per_removed_tube =
              row.tubes_removed > 0 ? static_cast<double>(row.picks) / row.tubes_removed : 0.0;
          row.clearance = row.tubes > 0 ? static_cast<double>(row.tubes_removed) / row.tubes : 0.0;
          row.median_cycle_s = Median(cycles);
          row.median_clearing_s = Median(clearings);
          rows.push_back(row);
        }
      }
    }
  }
  return rows;
}

std::string ClearBenchCsv(const std::vector<ClearBenchRow>& rows) {
  std::ostringstream s;
  s << "spec,policy,pipeline,bins,tubes,picks,successful_picks,entangled_picks,tubes_removed,"
       "cleared_bins,success_rate,picks_per_removed_tube,entangled_rate,clearance,"
       "median_cycle_s,median_clearing_s,dropped_picks,missed_picks,wrong_tube_picks,"
       "no_grasp_picks,disturbing_successes,motion\n";
  for (const auto& r : rows) {
    s << r.spec << "," << r.policy << "," << r.pipeline << "," << r.bins << "," << r.tubes << ","
      << r.picks << "," << r.successful_picks << "," << r.entangled_picks << "," << r.tubes_removed
      << "," << r.cleared_bins << "," << Fixed(r.success_rate, 4) << ","
      << Fixed(r.picks_per_removed_tube, 4) << "," << Fixed(r.entangled_rate, 4) << ","
      << Fixed(r.clearance, 4) << "," << Fixed(r.median_cycle_s, 4) << ","
      << Fixed(r.median_clearing_s, 3) << "," << r.dropped_picks << "," << r.missed_picks << ","
      << r.wrong_tube_picks << "," << r.no_grasp_picks << "," << r.disturbing_successes << ","
      << r.motion << "\n";
  }
  return s.str();
}

std::string ClearBenchMarkdown(const std::vector<ClearBenchRow>& rows) {
  std::ostringstream s;
  s << "| spec | policy | motion | pipeline | bins | picks | success rate | picks per removed tube "
       "| "
       "entangled-pick rate | clearance | bins cleared | median cycle (s) | median clearing (s) |\n"
       "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& r : rows) {
    s << "| " << r.spec << " | " << r.policy << " | " << r.motion << " | " << r.pipeline << " | "
      << r.bins << " | " << r.picks << " | " << Fixed(r.success_rate, 3) << " | "
      << Fixed(r.picks_per_removed_tube, 2) << " | " << Fixed(r.entangled_rate, 3) << " | "
      << Fixed(r.clearance, 3) << " | " << r.cleared_bins << "/" << r.bins << " | "
      << Fixed(r.median_cycle_s, 3) << " | " << Fixed(r.median_clearing_s, 2) << " |\n";
  }
  s << "\n| spec | policy | motion | pipeline | picks | success | entangled | dropped | missed | "
       "wrong tube | no grasp | successes that disturbed a neighbour |\n"
       "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& r : rows) {
    s << "| " << r.spec << " | " << r.policy << " | " << r.motion << " | " << r.pipeline << " | "
      << r.picks << " | " << r.successful_picks << " | " << r.entangled_picks << " | "
      << r.dropped_picks << " | " << r.missed_picks << " | " << r.wrong_tube_picks << " | "
      << r.no_grasp_picks << " | " << r.disturbing_successes << " |\n";
  }
  return s.str();
}

}  // namespace tangle
