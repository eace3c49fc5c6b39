#pragma once
// TUMBLER_HD marks the physics functions that both backends call: the CPU loops compile
// them as ordinary inline functions, nvcc as __host__ __device__. One source of physics.
#if defined(__CUDACC__)
#define TUMBLER_HD __host__ __device__ __forceinline__
#else
#define TUMBLER_HD inline
#endif
