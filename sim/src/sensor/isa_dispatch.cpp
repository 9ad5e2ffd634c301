#include "sensor/isa_dispatch.h"

#include <cstring>

#include "sensor/alone_kernels.h"
#include "sensor/box_kernels.h"
#include "sensor/capsule_kernels.h"
#include "sensor/noise_kernels.h"
#include "sensor/shading.h"

namespace tangle::sensor_internal {
namespace {

void CapsuleIntersectBaseline(const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
void CapsuleOccludedBaseline(const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}
void BinIntersectBaseline(const RTCIntersectFunctionNArguments* args) { BinIntersectBody(args); }

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TANGLE_X86_KERNELS 1
// The capsule callbacks compiled for three instruction sets: the lane loops of
// capsule_kernels.h then run 8, 4 or 2 rays per instruction. They compute the same bits:
// every lane is the same sequence of IEEE-rounded operations (no FMA contraction, see
// sim/CMakeLists.txt, and no reassociation), whatever the vector width.
// SensorDeterminism.FramesDoNotDependOnTheCpuKernels compares whole frames across the three; it
// cannot see a difference that every float output rounds away (with FMA contraction allowed it
// still passed), so the guarantee is the build flags.
__attribute__((target("avx512f"))) void CapsuleIntersectAvx512(
    const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
__attribute__((target("avx512f"))) void CapsuleOccludedAvx512(
    const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}
__attribute__((target("avx512f"))) void BinIntersectAvx512(
    const RTCIntersectFunctionNArguments* args) {
  BinIntersectBody(args);
}
__attribute__((target("avx2"))) void CapsuleIntersectAvx2(
    const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
__attribute__((target("avx2"))) void CapsuleOccludedAvx2(
    const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}
__attribute__((target("avx2"))) void BinIntersectAvx2(const RTCIntersectFunctionNArguments* args) {
  BinIntersectBody(args);
}
#endif

inline __attribute__((always_inline)) void ShadeBody(ShadedLanes* lanes, const FrameSetup& f,
                                                     int n) {
  if (f.projector_shadowing) {
    ShadeLanes<true>(lanes, f, n);
  } else {
    ShadeLanes<false>(lanes, f, n);
  }
}
void ShadeBaseline(ShadedLanes* lanes, const FrameSetup& f, int n) { ShadeBody(lanes, f, n); }
#ifdef TANGLE_X86_KERNELS
__attribute__((target("avx512f"))) void ShadeAvx512(ShadedLanes* lanes, const FrameSetup& f,
                                                    int n) {
  ShadeBody(lanes, f, n);
}
__attribute__((target("avx2"))) void ShadeAvx2(ShadedLanes* lanes, const FrameSetup& f, int n) {
  ShadeBody(lanes, f, n);
}
#endif

void NoiseBaseline(NoiseLanes* lanes, const NoiseParams& n, const NoiseSetup& ns) {
  NoiseLanesBody(lanes, n, ns);
}
#ifdef TANGLE_X86_KERNELS
// AVX-512DQ for the 64-bit multiplies and integer conversions of the hashes.
__attribute__((target("avx512f,avx512dq"))) void NoiseAvx512(NoiseLanes* lanes,
                                                             const NoiseParams& n,
                                                             const NoiseSetup& ns) {
  NoiseLanesBody(lanes, n, ns);
}
__attribute__((target("avx2"))) void NoiseAvx2(NoiseLanes* lanes, const NoiseParams& n,
                                               const NoiseSetup& ns) {
  NoiseLanesBody(lanes, n, ns);
}
#endif

int AloneBlockBaseline(const AloneTube& alone, const FrameSetup& f, const AloneRays& rays,
                       const int* candidates, int n_candidates) {
  return AloneBlockBody(alone, f, rays, candidates, n_candidates);
}
#ifdef TANGLE_X86_KERNELS
__attribute__((target("avx512f"))) int AloneBlockAvx512(const AloneTube& alone, const FrameSetup& f,
                                                        const AloneRays& rays,
                                                        const int* candidates, int n_candidates) {
  return AloneBlockBody(alone, f, rays, candidates, n_candidates);
}
__attribute__((target("avx2"))) int AloneBlockAvx2(const AloneTube& alone, const FrameSetup& f,
                                                   const AloneRays& rays, const int* candidates,
                                                   int n_candidates) {
  return AloneBlockBody(alone, f, rays, candidates, n_candidates);
}
#endif

}  // namespace

CapsuleKernels ChooseCapsuleKernels(const std::string& embree_config) {
  std::string isa;
  const std::size_t at = embree_config.find("isa=");
  if (at != std::string::npos) {
    const std::size_t begin = at + 4;
    isa = embree_config.substr(begin, embree_config.find_first_of(", ", begin) - begin);
  }
#ifdef TANGLE_X86_KERNELS
  const bool pinned = !isa.empty();
  const bool avx512_allowed = !pinned || isa.find("avx512") != std::string::npos;
  __builtin_cpu_init();
  if (avx512_allowed && __builtin_cpu_supports("avx512f")) {
    return {CapsuleIntersectAvx512, CapsuleOccludedAvx512, BinIntersectAvx512, "avx512f"};
  }
  if ((avx512_allowed || isa == "avx2") && __builtin_cpu_supports("avx2")) {
    return {CapsuleIntersectAvx2, CapsuleOccludedAvx2, BinIntersectAvx2, "avx2"};
  }
#endif
  return {CapsuleIntersectBaseline, CapsuleOccludedBaseline, BinIntersectBaseline, "baseline"};
}

ShadeFunction ShadeKernel(const char* isa) {
#ifdef TANGLE_X86_KERNELS
  if (std::strcmp(isa, "avx512f") == 0) return ShadeAvx512;
  if (std::strcmp(isa, "avx2") == 0) return ShadeAvx2;
#endif
  return ShadeBaseline;
}

AloneBlockFunction AloneBlockKernel(const char* isa) {
#ifdef TANGLE_X86_KERNELS
  if (std::strcmp(isa, "avx512f") == 0) return AloneBlockAvx512;
  if (std::strcmp(isa, "avx2") == 0) return AloneBlockAvx2;
#endif
  return AloneBlockBaseline;
}

NoiseFunction NoiseKernel(const char* isa) {
#ifdef TANGLE_X86_KERNELS
  __builtin_cpu_init();
  if (std::strcmp(isa, "avx512f") == 0 && __builtin_cpu_supports("avx512dq")) return NoiseAvx512;
  if (std::strcmp(isa, "avx512f") == 0 || std::strcmp(isa, "avx2") == 0) return NoiseAvx2;
#endif
  return NoiseBaseline;
}

}  // namespace tangle::sensor_internal
