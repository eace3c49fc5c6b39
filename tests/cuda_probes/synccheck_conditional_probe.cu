// Is compute-sanitizer's synccheck report on the graph path (README, "Known problem";
// issue 3) the tool's or the code's? On the H100 (2026-12-15) synccheck reported 128
// "divergent thread(s) in warp" barrier errors in CUB's BlockReduce of the rebuild kernel
// sum_chunks when it ran inside the body of a conditional graph node, and none when the
// same kernels were launched plainly. This probe runs one kernel of the same shape (a
// block-uniform flag check, then cub::BlockReduce<int, 128>::Sum of 16 items per thread,
// as engine/cuda/neighbour_kernels.cuh's sum_chunk) in four ways:
//   plain        a plain launch
//   graph        a kernel node of a graph
//   conditional  in the body of an IF conditional node that a device kernel opens
//                (cudaGraphSetConditional), as the graph path's rebuild nodes are
//   conditional_noflag  the same without the flag check
// and checks every block's sum against the host's. If synccheck reports the conditional
// modes and not the others on this kernel, whose barriers are block-uniform by
// construction, the report is the tool's, not tumbler's. With a second argument `engine`
// the kernel is the engine's own sum_chunks (one chunk of 1,001 cell entries, so that
// warps 2-3 read past the end, as on the tiny scene) in the first three ways.
//   compute-sanitizer --tool synccheck synccheck_conditional_probe conditional [engine]
// Exit code 0: the sums are right; 1: a wrong sum; 2: bad usage or a CUDA error.
#include <cuda_runtime.h>

#include <cstdio>
#include <cstring>
#include <vector>

#include "engine/cuda/neighbour_kernels.cuh"

namespace {

// The engine's block size, items per thread and reduction (neighbour_kernels.cuh).
constexpr int kThreads = engine::cuda::kBlock;
constexpr int kItems = engine::cuda::kScanItems;
constexpr int kBlocks = 8;
using engine::cuda::SumBlock;

bool check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) std::fprintf(stderr, "%s: %s\n", what, cudaGetErrorString(e));
  return e == cudaSuccess;
}
#define PROBE_CHECK(call) \
  if (!check((call), #call)) return 2

template <bool kFlagCheck>
__global__ void sum_blocks(const int* flag, const int* in, int* out) {
  if (kFlagCheck && !flag[0]) return;
  __shared__ typename SumBlock::TempStorage storage;
  const int first = blockIdx.x * kThreads * kItems + threadIdx.x * kItems;
  int s = 0;
#pragma unroll
  for (int k = 0; k < kItems; ++k) s += in[first + k];
  const int total = SumBlock(storage).Sum(s);
  if (threadIdx.x == 0) out[blockIdx.x] = total;
  __syncthreads();
}

__global__ void open_condition(cudaGraphConditionalHandle h, const int* flag) {
  if (threadIdx.x == 0 && blockIdx.x == 0) cudaGraphSetConditional(h, flag[0] ? 1u : 0u);
}

cudaGraphNode_t add_kernel(cudaGraph_t g, cudaGraphNode_t after, void* func, int blocks, int threads,
                           void** args) {
  cudaKernelNodeParams p{};
  p.func = func;
  p.gridDim = dim3(blocks);
  p.blockDim = dim3(threads);
  p.kernelParams = args;
  cudaGraphNode_t node = nullptr;
  if (!check(cudaGraphAddKernelNode(&node, g, after ? &after : nullptr, after ? 1 : 0, &p),
             "cudaGraphAddKernelNode"))
    return nullptr;
  return node;
}

}  // namespace

int main(int argc, char** argv) {
  const char* mode = argc > 1 ? argv[1] : "";
  const bool plain = !std::strcmp(mode, "plain"), graph = !std::strcmp(mode, "graph");
  const bool conditional = !std::strcmp(mode, "conditional");
  const bool noflag = !std::strcmp(mode, "conditional_noflag");
  const bool engine_kernel = argc > 2 && !std::strcmp(argv[2], "engine");
  if ((!plain && !graph && !conditional && !noflag) || (argc > 2 && !engine_kernel) || (engine_kernel && noflag)) {
    std::fprintf(stderr, "usage: %s plain|graph|conditional|conditional_noflag [engine]\n", argv[0]);
    return 2;
  }
  const int n = kBlocks * kThreads * kItems;
  std::vector<int> in(n);
  for (int i = 0; i < n; ++i) in[i] = (i * 7919) % 1000 - 500;
  std::vector<int> expected(kBlocks, 0);
  for (int i = 0; i < n; ++i) expected[i / (kThreads * kItems)] += in[i];

  int *d_flag = nullptr, *d_in = nullptr, *d_out = nullptr;
  PROBE_CHECK(cudaMalloc(&d_flag, sizeof(int)));
  PROBE_CHECK(cudaMalloc(&d_in, n * sizeof(int)));
  PROBE_CHECK(cudaMalloc(&d_out, kBlocks * sizeof(int)));
  const int one = 1;
  PROBE_CHECK(cudaMemcpy(d_flag, &one, sizeof(int), cudaMemcpyHostToDevice));
  PROBE_CHECK(cudaMemcpy(d_in, in.data(), n * sizeof(int), cudaMemcpyHostToDevice));
  PROBE_CHECK(cudaMemset(d_out, 0, kBlocks * sizeof(int)));
  cudaStream_t stream;
  PROBE_CHECK(cudaStreamCreate(&stream));

  void* func = noflag ? reinterpret_cast<void*>(&sum_blocks<false>) : reinterpret_cast<void*>(&sum_blocks<true>);
  void* probe_args[] = {&d_flag, &d_in, &d_out};
  void** args = probe_args;
  int blocks = kBlocks;
  // The engine's kernel: only the fields sum_chunks reads (flags, grid, cell_start) and
  // writes (scan_sums) are set; 10 x 10 x 10 cells = 1,001 entries, one chunk.
  engine::cuda::DeviceView view{};
  void* view_args[] = {&view};
  if (engine_kernel) {
    view.flags = d_flag;
    view.grid.dims[0] = view.grid.dims[1] = view.grid.dims[2] = 10;
    view.cell_start = d_in;
    view.scan_sums = d_out;
    func = reinterpret_cast<void*>(&engine::cuda::sum_chunks);
    args = view_args;
    blocks = engine::cuda::scan_chunks(view.grid);
    const int total = engine::cuda::cell_entries(view.grid);
    expected.assign(kBlocks, 0);
    for (int i = 0; i < total; ++i) expected[i / engine::cuda::kScanChunk] += in[i];
  }
  if (plain) {
    PROBE_CHECK(cudaLaunchKernel(func, dim3(blocks), dim3(kThreads), args, 0, stream));
  } else {
    cudaGraph_t g;
    PROBE_CHECK(cudaGraphCreate(&g, 0));
    if (graph) {
      if (!add_kernel(g, nullptr, func, blocks, kThreads, args)) return 2;
    } else {
      cudaGraphConditionalHandle h;
      PROBE_CHECK(cudaGraphConditionalHandleCreate(&h, g, 0, cudaGraphCondAssignDefault));
      void* open_args[] = {&h, &d_flag};
      cudaGraphNode_t open = add_kernel(g, nullptr, reinterpret_cast<void*>(&open_condition), 1, 32, open_args);
      if (!open) return 2;
      cudaGraphNodeParams cp{};
      cp.type = cudaGraphNodeTypeConditional;
      cp.conditional.handle = h;
      cp.conditional.type = cudaGraphCondTypeIf;
      cp.conditional.size = 1;
      cudaGraphNode_t cond;
      PROBE_CHECK(cudaGraphAddNode(&cond, g, &open, nullptr, 1, &cp));
      if (!add_kernel(cp.conditional.phGraph_out[0], nullptr, func, blocks, kThreads, args)) return 2;
    }
    cudaGraphExec_t exec;
    PROBE_CHECK(cudaGraphInstantiate(&exec, g, 0));
    PROBE_CHECK(cudaGraphLaunch(exec, stream));
    PROBE_CHECK(cudaStreamSynchronize(stream));
    PROBE_CHECK(cudaGraphExecDestroy(exec));
    PROBE_CHECK(cudaGraphDestroy(g));
  }
  PROBE_CHECK(cudaStreamSynchronize(stream));
  std::vector<int> out(blocks);
  PROBE_CHECK(cudaMemcpy(out.data(), d_out, blocks * sizeof(int), cudaMemcpyDeviceToHost));
  int wrong = 0;
  for (int b = 0; b < blocks; ++b) wrong += out[b] != expected[b];
  std::printf("%s (%s kernel): %d of %d block sums right\n", mode, engine_kernel ? "engine" : "probe",
              blocks - wrong, blocks);
  cudaFree(d_flag);
  cudaFree(d_in);
  cudaFree(d_out);
  cudaStreamDestroy(stream);
  return wrong == 0 ? 0 : 1;
}
