#pragma once
// Space-filling designs for surrogate training data: Latin hypercube, Sobol (plain and
// scrambled), and designs stratified over one integer factor (e.g. the blade count N_b).
//
// Reproducibility: a seed gives the same design on every machine and standard library.
// That rules out std::uniform_*_distribution and std::shuffle, whose algorithms the
// standard leaves to the implementation. The only random source is std::mt19937_64
// (specified bit for bit), seeded with the seed as given; its 64-bit outputs are turned
// into numbers by the functions below, and every design consumes them in a documented
// order, so changing that order changes designs and must be treated like a format change.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace study {

// [0,1) on the 2^-53 grid: the top 53 bits of one output, (x >> 11) * 2^-53.
double uniform01(std::mt19937_64& rng);
// Uniform integer in [0, n), n >= 1, without modulo bias: outputs below 2^64 mod n are
// rejected, then the rest reduced mod n. One output per draw except on rejection.
std::uint64_t uniform_index(std::mt19937_64& rng, std::uint64_t n);

// n points in [0,1)^d (n >= 0, d >= 0; negative throws std::invalid_argument).
// Latin hypercube: in every dimension floor(x * n) takes each value 0..n-1 exactly once,
// the position inside the stratum uniform, strata permuted independently per dimension.
// (Where rounding of (k + u) / n would land on a neighbouring stratum, x is moved by ulps
// back into stratum k, so the property holds exactly as floor(x * n) computes it.)
// Draw order: for dimension 0..d-1, a Fisher-Yates shuffle (i = n-1 down to 1, swap with
// uniform_index(i + 1)), then n offsets uniform01 in point order.
std::vector<std::vector<double>> latin_hypercube(int n, int d, std::uint64_t seed);

// Dimensions the Sobol generators support (hard-coded Joe-Kuo direction numbers).
constexpr int kSobolMaxDimension = 18;

// The Sobol sequence with the Joe & Kuo (2008) "new-joe-kuo-6.21201" direction numbers,
// points skip .. skip+n-1 in Gray-code order (the order of Joe & Kuo's own generator and
// of most libraries; point 0 is the origin), unscrambled. Coordinates are exact multiples
// of 2^-52. Throws std::invalid_argument for d > kSobolMaxDimension or an index >= 2^52.
std::vector<std::vector<double>> sobol(int n, int d, std::uint64_t skip = 0);

// Scrambled Sobol: points 0..n-1 of sobol() after a random linear matrix scramble plus
// digital shift (Matousek 1998), seeded. Per dimension, the 52 base-2 digits x of a point
// become y = M x + e over GF(2), M lower triangular with unit diagonal (digit k of y
// depends on digits 1..k of x only) and e a random shift. Because the first m digits are
// mapped bijectively by the first m digits, every elementary interval goes to an
// elementary interval of the same shape, so the (t,m,d)-net properties survive: for
// n = 2^m each 1-D projection has one point per interval of length 1/n, and dims 1-2 stay
// a (0,m,2)-net. Point 0 is no longer the origin. Draw order: for dimension 0..d-1, the
// columns of M for digits 1..51 in that order (each column's below-diagonal part is the
// low bits of one output; digit 52's column is the diagonal alone), then e (the top 52
// bits of one output).
std::vector<std::vector<double>> scrambled_sobol(int n, int d, std::uint64_t seed);

// One independent design of n_per_level points over the d continuous dimensions for
// each level index 0..levels-1 of an integer factor (the caller maps index to value,
// e.g. 0,1,2 -> N_b = 2,3,4). Points come grouped by level, in level order.
// method "lhs" -> latin_hypercube, "sobol" -> scrambled_sobol (the unscrambled sequence
// would give every level the same design); anything else throws std::invalid_argument.
// Level k's seed is splitmix64(seed + (k + 1) * 0x9E3779B97F4A7C15): adjacent levels get
// unrelated generator states, and a level's design does not depend on `levels`.
struct StratifiedPoint {
  int level;
  std::vector<double> x;
};
std::vector<StratifiedPoint> stratified(const std::string& method, int levels, int n_per_level,
                                        int d, std::uint64_t seed);

// lo + u * (hi - lo) per coordinate. Throws std::invalid_argument unless the three sizes
// agree and lo <= hi everywhere.
std::vector<double> scale_to_bounds(const std::vector<double>& u, const std::vector<double>& lo,
                                    const std::vector<double>& hi);

}  // namespace study
