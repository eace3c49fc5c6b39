#include "engine/cpu/neighbour_list.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace engine {

int CellGrid::cell_coord(double v, int axis) const {
  const double c = std::floor((v - origin[axis]) / cell);
  // Clamping keeps runaway particles in the border cells; it is monotone and moves no two
  // points further than one cell apart, so no pair within the cut-off is missed. It is
  // done in double so a NaN or huge coordinate never reaches an int conversion.
  if (!(c >= 0.0)) return 0;
  if (c >= dims[axis] - 1) return dims[axis] - 1;
  return static_cast<int>(c);
}

void CellGrid::build(const std::vector<Vec3>& x, double min_cell) {
  const std::size_t n = x.size();
  double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                  std::numeric_limits<double>::max()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  for (const Vec3& p : x) {
    const double c[3] = {p.x, p.y, p.z};
    for (int a = 0; a < 3; ++a) {
      if (std::isfinite(c[a])) {
        lo[a] = std::min(lo[a], c[a]);
        hi[a] = std::max(hi[a], c[a]);
      }
    }
  }
  // Never more than about 4 cells per particle: a sparse scene (a validation case in a
  // big drum) gets larger cells instead of a huge empty grid.
  // Counted in doubles: a blown-up state (caught by the stability check a few steps
  // later) may have absurd extents that would overflow an int.
  cell = min_cell;
  const double max_cells = 4.0 * static_cast<double>(n) + 64.0;
  double extent[3];
  for (int a = 0; a < 3; ++a) extent[a] = n && hi[a] >= lo[a] ? hi[a] - lo[a] : 0.0;
  for (;;) {
    double total = 1.0;
    for (int a = 0; a < 3; ++a) total *= std::floor(extent[a] / cell) + 1.0;
    if (total <= max_cells) break;
    cell *= 1.25;
  }
  for (int a = 0; a < 3; ++a) dims[a] = static_cast<int>(std::floor(extent[a] / cell)) + 1;
  for (int a = 0; a < 3; ++a) origin[a] = n ? lo[a] : 0.0;

  const std::size_t cells = static_cast<std::size_t>(dims[0]) * dims[1] * dims[2];
  cell_of.resize(n);
  cell_start.assign(cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = (static_cast<std::size_t>(cell_coord(x[i].z, 2)) * dims[1] +
                           cell_coord(x[i].y, 1)) * dims[0] + cell_coord(x[i].x, 0);
    cell_of[i] = static_cast<std::uint32_t>(c);
    ++cell_start[c + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start[c + 1] += cell_start[c];
  sorted.resize(n);
  std::vector<std::uint32_t> fill(cell_start.begin(), cell_start.end() - 1);
  for (std::size_t i = 0; i < n; ++i) sorted[fill[cell_of[i]]++] = static_cast<std::uint32_t>(i);
}

namespace {

// Calls f(j) for every particle j != i in the 27 cells around i's cell.
template <class F>
void for_each_nearby(const CellGrid& g, const Vec3& p, std::size_t i, F&& f) {
  const int c[3] = {g.cell_coord(p.x, 0), g.cell_coord(p.y, 1), g.cell_coord(p.z, 2)};
  for (int dz = -1; dz <= 1; ++dz) {
    const int z = c[2] + dz;
    if (z < 0 || z >= g.dims[2]) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      const int y = c[1] + dy;
      if (y < 0 || y >= g.dims[1]) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = c[0] + dx;
        if (x < 0 || x >= g.dims[0]) continue;
        const std::size_t cell = (static_cast<std::size_t>(z) * g.dims[1] + y) * g.dims[0] + x;
        for (std::uint32_t s = g.cell_start[cell]; s < g.cell_start[cell + 1]; ++s) {
          const std::uint32_t j = g.sorted[s];
          if (j != i) f(j);
        }
      }
    }
  }
}

}  // namespace

void NeighbourList::build(const std::vector<Vec3>& x, const std::vector<double>& radius,
                          const std::vector<std::uint32_t>& id, double skin) {
  const std::size_t n = x.size();
  double r_max = 0.0;
  for (double r : radius) r_max = std::max(r_max, r);
  CellGrid grid;
  grid.build(x, 2.0 * r_max + skin);

  auto within = [&](std::size_t i, std::uint32_t j) {
    const double reach = radius[i] + radius[j] + skin;
    return norm2(x[i] - x[j]) < reach * reach;
  };

  // Pass 1: row lengths, to size the fixed stride.
  std::vector<int> new_count(n, 0);
#pragma omp parallel for schedule(static) if (n > 512)
  for (std::size_t i = 0; i < n; ++i) {
    int c = 0;
    for_each_nearby(grid, x[i], i, [&](std::uint32_t j) { c += within(i, j) ? 1 : 0; });
    new_count[i] = c;
  }
  int stride = 1;
  for (int c : new_count) stride = std::max(stride, c);

  std::vector<std::uint32_t> new_index(n * stride);
  std::vector<std::uint32_t> new_partner(n * stride);
  std::vector<Vec3> new_history(n * stride);
  const bool have_old = count_.size() == n;

  // Pass 2: fill, sort by partner id, carry history by merging with the old sorted row.
#pragma omp parallel for schedule(static) if (n > 512)
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t* row = &new_index[i * stride];
    int c = 0;
    for_each_nearby(grid, x[i], i, [&](std::uint32_t j) {
      if (within(i, j)) row[c++] = j;
    });
    std::sort(row, row + c, [&](std::uint32_t a, std::uint32_t b) { return id[a] < id[b]; });
    std::uint32_t* pid = &new_partner[i * stride];
    Vec3* hist = &new_history[i * stride];
    int old_k = 0;
    const int old_c = have_old ? count_[i] : 0;
    for (int k = 0; k < c; ++k) {
      pid[k] = id[row[k]];
      hist[k] = Vec3{};
      while (old_k < old_c && partner_[i * stride_ + old_k] < pid[k]) ++old_k;
      if (old_k < old_c && partner_[i * stride_ + old_k] == pid[k]) {
        hist[k] = history_[i * stride_ + old_k];
      }
    }
  }
  stride_ = stride;
  count_ = std::move(new_count);
  index_ = std::move(new_index);
  partner_ = std::move(new_partner);
  history_ = std::move(new_history);
}

void NeighbourList::permute_rows(const std::vector<std::uint32_t>& perm) {
  const std::size_t n = perm.size();
  if (count_.size() != n) return;
  std::vector<int> count(n);
  std::vector<std::uint32_t> index(n * stride_), partner(n * stride_);
  std::vector<Vec3> history(n * stride_);
  for (std::size_t p = 0; p < n; ++p) {
    const std::size_t o = perm[p];
    count[p] = count_[o];
    std::copy_n(&index_[o * stride_], stride_, &index[p * stride_]);
    std::copy_n(&partner_[o * stride_], stride_, &partner[p * stride_]);
    std::copy_n(&history_[o * stride_], stride_, &history[p * stride_]);
  }
  count_ = std::move(count);
  index_ = std::move(index);  // stale until the next build(), which always follows
  partner_ = std::move(partner);
  history_ = std::move(history);
}

void NeighbourList::clear() {
  stride_ = 0;
  count_.clear();
  index_.clear();
  partner_.clear();
  history_.clear();
}

int NeighbourList::max_count() const {
  int m = 0;
  for (int c : count_) m = std::max(m, c);
  return m;
}

}  // namespace engine
