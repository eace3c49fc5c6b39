#include "study/sampling.hpp"

#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace study {

namespace {

// Digits per Sobol coordinate: 52 keeps every coordinate (an integer / 2^52) exact in a
// double and allows 2^52 points, far more than any DEM study will run.
constexpr int kBits = 52;
constexpr std::uint64_t kMaxIndex = std::uint64_t{1} << kBits;

// new-joe-kuo-6.21201, dimensions 2..18: degree s of the primitive polynomial, its
// coefficients a (the inner bits a_1..a_{s-1}) and the initial odd m_1..m_s.
// Dimension 1 is not in the file: all its m_k are 1 (the van der Corput sequence).
struct JoeKuo {
  int s;
  unsigned a;
  std::array<unsigned, 6> m;
};
constexpr std::array<JoeKuo, kSobolMaxDimension - 1> kJoeKuo{{
    {1, 0, {1}},
    {2, 1, {1, 3}},
    {3, 1, {1, 3, 1}},
    {3, 2, {1, 1, 1}},
    {4, 1, {1, 1, 3, 3}},
    {4, 4, {1, 3, 5, 13}},
    {5, 2, {1, 1, 5, 5, 17}},
    {5, 4, {1, 1, 5, 5, 5}},
    {5, 7, {1, 1, 7, 11, 19}},
    {5, 11, {1, 1, 5, 1, 1}},
    {5, 13, {1, 1, 1, 3, 11}},
    {5, 14, {1, 3, 5, 5, 31}},
    {6, 1, {1, 3, 3, 9, 7, 49}},
    {6, 13, {1, 1, 1, 15, 21, 21}},
    {6, 16, {1, 3, 1, 13, 27, 49}},
    {6, 19, {1, 1, 1, 15, 7, 5}},
    {6, 22, {1, 3, 1, 15, 13, 25}},
}};

using Directions = std::array<std::uint64_t, kBits>;  // V_1..V_52 scaled by 2^52

// Bratley & Fox's recurrence on V = m / 2^k (Joe & Kuo's reference code, in 52 bits):
// V_k = V_{k-s} ^ (V_{k-s} >> s) ^ sum_{i=1}^{s-1} a_i V_{k-i}.
Directions direction_numbers(int dim) {
  Directions v{};
  if (dim == 0) {
    for (int k = 0; k < kBits; ++k) v[k] = std::uint64_t{1} << (kBits - 1 - k);
    return v;
  }
  const JoeKuo& p = kJoeKuo[static_cast<std::size_t>(dim - 1)];
  for (int k = 0; k < p.s; ++k) v[k] = std::uint64_t{p.m[k]} << (kBits - 1 - k);
  for (int k = p.s; k < kBits; ++k) {
    v[k] = v[k - p.s] ^ (v[k - p.s] >> p.s);
    for (int i = 1; i < p.s; ++i)
      if ((p.a >> (p.s - 1 - i)) & 1u) v[k] ^= v[k - i];
  }
  return v;
}

// Point `index` in Gray-code order: XOR of V_k over the set bits k of gray(index).
// Computed directly rather than by the usual incremental update so that `skip` costs
// nothing and each point stands alone.
std::uint64_t sobol_digits(const Directions& v, std::uint64_t index) {
  std::uint64_t g = index ^ (index >> 1);
  std::uint64_t x = 0;
  for (int k = 0; g != 0; ++k, g >>= 1)
    if (g & 1u) x ^= v[static_cast<std::size_t>(k)];
  return x;
}

constexpr double kTwoPowMinus52 = 1.0 / static_cast<double>(kMaxIndex);

void check_sizes(int n, int d) {
  if (n < 0 || d < 0) throw std::invalid_argument("sampling: n and d must be >= 0");
}

void check_sobol(int n, int d, std::uint64_t skip) {
  check_sizes(n, d);
  if (d > kSobolMaxDimension)
    throw std::invalid_argument("sobol: at most " + std::to_string(kSobolMaxDimension) +
                                " dimensions are hard-coded, got " + std::to_string(d));
  if (skip > kMaxIndex || static_cast<std::uint64_t>(n) > kMaxIndex - skip)
    throw std::invalid_argument("sobol: point index beyond 2^52");
}

std::vector<std::vector<double>> sobol_from(const std::vector<Directions>& dirs,
                                            const std::vector<std::uint64_t>& shift, int n,
                                            std::uint64_t skip) {
  std::vector<std::vector<double>> pts(static_cast<std::size_t>(n),
                                       std::vector<double>(dirs.size()));
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = 0; j < dirs.size(); ++j)
      pts[i][j] =
          static_cast<double>(sobol_digits(dirs[j], skip + i) ^ shift[j]) * kTwoPowMinus52;
  return pts;
}

std::uint64_t splitmix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace

double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // 2^-53
}

std::uint64_t uniform_index(std::mt19937_64& rng, std::uint64_t n) {
  if (n == 0) throw std::invalid_argument("uniform_index: n must be >= 1");
  // 2^64 mod n in unsigned arithmetic; accepting r >= it leaves a multiple of n values.
  const std::uint64_t threshold = (0 - n) % n;
  for (;;) {
    const std::uint64_t r = rng();
    if (r >= threshold) return r % n;
  }
}

std::vector<std::vector<double>> latin_hypercube(int n, int d, std::uint64_t seed) {
  check_sizes(n, d);
  std::mt19937_64 rng(seed);
  std::vector<std::vector<double>> pts(static_cast<std::size_t>(n),
                                       std::vector<double>(static_cast<std::size_t>(d)));
  std::vector<int> perm(static_cast<std::size_t>(n));
  const double dn = n;
  for (int j = 0; j < d; ++j) {
    std::iota(perm.begin(), perm.end(), 0);
    for (int i = n - 1; i > 0; --i)
      std::swap(perm[static_cast<std::size_t>(i)],
                perm[uniform_index(rng, static_cast<std::uint64_t>(i) + 1)]);
    for (int i = 0; i < n; ++i) {
      const int k = perm[static_cast<std::size_t>(i)];
      double x = (k + uniform01(rng)) / dn;
      // (k + u) / n rounds: near the top k + u can round up to k + 1, and k / n * n can
      // come out just below k. Step by ulps until floor(x * n) agrees; rarely needed.
      while (x >= 1.0 || std::floor(x * dn) > k) x = std::nextafter(x, 0.0);
      while (std::floor(x * dn) < k) x = std::nextafter(x, 1.0);
      pts[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = x;
    }
  }
  return pts;
}

std::vector<std::vector<double>> sobol(int n, int d, std::uint64_t skip) {
  check_sobol(n, d, skip);
  std::vector<Directions> dirs;
  for (int j = 0; j < d; ++j) dirs.push_back(direction_numbers(j));
  return sobol_from(dirs, std::vector<std::uint64_t>(dirs.size(), 0), n, skip);
}

std::vector<std::vector<double>> scrambled_sobol(int n, int d, std::uint64_t seed) {
  check_sobol(n, d, 0);
  std::mt19937_64 rng(seed);
  std::vector<Directions> dirs;
  std::vector<std::uint64_t> shift;
  for (int j = 0; j < d; ++j) {
    // col[p] = column of M for the digit stored at bit p (digit kBits - p): the diagonal
    // bit p and random bits below it, i.e. in the later, finer digits.
    Directions col{};
    for (int p = kBits - 1; p > 0; --p)
      col[static_cast<std::size_t>(p)] =
          (std::uint64_t{1} << p) | (rng() & ((std::uint64_t{1} << p) - 1));
    col[0] = 1;
    shift.push_back(rng() >> (64 - kBits));
    // M is linear over GF(2), so scrambling the direction numbers once scrambles every
    // point: M (V_a ^ V_b) = M V_a ^ M V_b.
    Directions v = direction_numbers(j);
    for (std::uint64_t& vk : v) {
      std::uint64_t y = 0;
      for (int p = 0; p < kBits; ++p)
        if ((vk >> p) & 1u) y ^= col[static_cast<std::size_t>(p)];
      vk = y;
    }
    dirs.push_back(v);
  }
  return sobol_from(dirs, shift, n, 0);
}

std::vector<StratifiedPoint> stratified(const std::string& method, int levels, int n_per_level,
                                        int d, std::uint64_t seed) {
  if (method != "lhs" && method != "sobol")
    throw std::invalid_argument("stratified: method must be \"lhs\" or \"sobol\", got \"" +
                                method + "\"");
  if (levels < 0) throw std::invalid_argument("stratified: levels must be >= 0");
  check_sizes(n_per_level, d);
  std::vector<StratifiedPoint> out;
  out.reserve(static_cast<std::size_t>(levels) * static_cast<std::size_t>(n_per_level));
  for (int k = 0; k < levels; ++k) {
    const std::uint64_t s =
        splitmix64(seed + (static_cast<std::uint64_t>(k) + 1) * 0x9E3779B97F4A7C15ULL);
    auto pts = method == "lhs" ? latin_hypercube(n_per_level, d, s)
                               : scrambled_sobol(n_per_level, d, s);
    for (auto& x : pts) out.push_back({k, std::move(x)});
  }
  return out;
}

std::vector<double> scale_to_bounds(const std::vector<double>& u, const std::vector<double>& lo,
                                    const std::vector<double>& hi) {
  if (u.size() != lo.size() || u.size() != hi.size())
    throw std::invalid_argument("scale_to_bounds: u, lo and hi differ in size");
  std::vector<double> x(u.size());
  for (std::size_t k = 0; k < u.size(); ++k) {
    if (!(lo[k] <= hi[k]))
      throw std::invalid_argument("scale_to_bounds: lo > hi in coordinate " +
                                  std::to_string(k));
    x[k] = lo[k] + u[k] * (hi[k] - lo[k]);
  }
  return x;
}

}  // namespace study
