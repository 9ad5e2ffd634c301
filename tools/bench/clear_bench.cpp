// Bin clearing time (budgets: one cycle of a 10-tube bin <= 0.6 s median, clearing
// a whole 10-tube bin <= 15 s, on 2 cores). Clears a bin (default the paper bin with 10 tubes,
// policy highest, pipeline organized, two fingers) for several seeds, one clearing at a time,
// and prints per stage of a cycle (render, perceive, grasp, pick, resettle) the median wall
// time and the median process CPU time (every thread of this process). On a shared machine the
// wall time includes everyone else's jobs; the CPU time is the work done, so on an idle machine
// with 2 cores a stage takes between CPU / 2 and CPU of wall time. "build" is the part of render
// spent building and committing the sensor's scene (over the cycles that built one; the others
// kept the previous cycle's, the pile being unchanged), "frame" the rest of render.
// Usage: clear_bench [seeds (default 5)] [policy] [spec] [first seed (default 1)] [motion]
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "tangle/picking/clearing.h"
#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/io.h"

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Stage {
  const char* name;
  double (*of)(const tangle::CycleTimes&);
  std::vector<double> wall, cpu;
};

}  // namespace

int main(int argc, char** argv) {
  const int seeds = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  tangle::ClearOptions options;
  if (argc > 2) options.policy = argv[2];
  const std::string spec_name = argc > 3 ? argv[3] : "paper_bin_10";
  const int first_seed = argc > 4 ? std::atoi(argv[4]) : 1;
  if (argc > 5) options.pick.motion = tangle::ParseLiftMotion(argv[5], "motion");
  const tangle::SceneSpec base =
      tangle::ReadSceneSpec(tangle::DataDir() / "specs" / (spec_name + ".json"));
  std::printf("clear %s, policy %s, pipeline %s, motion %s, seeds %d..%d (times in s)\n",
              spec_name.c_str(), options.policy.c_str(), options.pipeline.c_str(),
              tangle::LiftMotionName(options.pick.motion), first_seed, first_seed + seeds - 1);
  std::vector<Stage> stages = {
      {"cycle", [](const tangle::CycleTimes& t) { return t.cycle_s; }, {}, {}},
      {"render", [](const tangle::CycleTimes& t) { return t.render_s; }, {}, {}},
      {"build", [](const tangle::CycleTimes& t) { return t.render_build_s; }, {}, {}},
      {"frame", [](const tangle::CycleTimes& t) { return t.render_s - t.render_build_s; }, {}, {}},
      {"perceive", [](const tangle::CycleTimes& t) { return t.perceive_s; }, {}, {}},
      {"grasp", [](const tangle::CycleTimes& t) { return t.grasp_s; }, {}, {}},
      {"oracle", [](const tangle::CycleTimes& t) { return t.oracle_s; }, {}, {}},
      {"pick", [](const tangle::CycleTimes& t) { return t.pick_s; }, {}, {}},
      {"settle", [](const tangle::CycleTimes& t) { return t.settle_s; }, {}, {}},
  };
  std::vector<double> clear_wall, clear_cpu;
  int cycles = 0, built = 0;
  std::printf("%5s %6s %7s %10s %10s %10s\n", "seed", "picks", "removed", "cycle_med", "clear_wall",
              "clear_cpu");
  for (int k = 0; k < seeds; ++k) {
    tangle::SceneSpec spec = base;
    spec.seed = static_cast<std::uint64_t>(first_seed + k);
    const double cpu0 = ProcessCpuSeconds();
    const tangle::ClearResult r = tangle::RunClearing(spec, options);
    const double cpu = ProcessCpuSeconds() - cpu0;
    std::vector<double> c;
    for (const auto& row : r.rows) {
      ++cycles;
      const bool build = row.times.render_build_s > 0.0;
      built += build;
      c.push_back(row.times.cycle_s);
      for (Stage& s : stages) {
        if (std::string(s.name) == "build" && !build) continue;
        s.wall.push_back(s.of(row.times));
        s.cpu.push_back(s.of(row.cpu_times));
      }
    }
    clear_wall.push_back(r.total_s);
    clear_cpu.push_back(cpu);
    std::printf("%5d %6d %7d %10.3f %10.2f %10.2f\n", first_seed + k, r.picks, r.tubes_removed,
                Median(c), r.total_s, cpu);
  }
  std::printf("\nmedian over %d cycles (%d built the sensor scene, %d kept it):\n", cycles, built,
              cycles - built);
  std::printf("%10s %9s %9s\n", "stage", "wall", "cpu");
  for (const Stage& s : stages) {
    std::printf("%10s %9.4f %9.4f\n", s.name, Median(s.wall), Median(s.cpu));
  }
  std::printf("%10s %9.2f %9.2f\n", "clearing", Median(clear_wall), Median(clear_cpu));
  std::printf("budgets: cycle <= 0.6 s, clearing a 10-tube bin <= 15 s\n");
  return 0;
}
