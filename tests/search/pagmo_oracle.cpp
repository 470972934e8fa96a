// pagmo2 in a translation unit of its own. pagmo's classes hold Eigen
// objects that libpagmo allocates; Eigen chooses its allocator by
// configuration (under AddressSanitizer it stops trusting malloc's alignment
// and switches to its own aligned blocks), so every pagmo object must be
// made and destroyed where Eigen is configured as libpagmo was built: this
// file is compiled with EIGEN_MALLOC_ALREADY_ALIGNED=1 (CMakeLists.txt),
// and nothing Eigen crosses its interface.
#include "pagmo_oracle.hpp"

#include <cmath>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>

namespace {

struct Udp {
  std::function<double(const std::vector<double>&)> f;
  int n = 2;
  pagmo::vector_double fitness(const pagmo::vector_double& x) const { return {f(x)}; }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {pagmo::vector_double(n, 0.0), pagmo::vector_double(n, 1.0)};
  }
};

}  // namespace

double pagmo_cmaes_best(const std::function<double(const std::vector<double>&)>& f, int n,
                        long budget, unsigned seed) {
  const int lambda = 4 + static_cast<int>(std::floor(3.0 * std::log(n)));
  pagmo::problem prob{Udp{f, n}};
  pagmo::population pop{prob, static_cast<pagmo::population::size_type>(lambda), seed};
  pagmo::cmaes algo(static_cast<unsigned>(budget / lambda - 1), -1, -1, -1, -1, 0.3, 1e-14, 1e-14,
                    false, true, seed);
  pop = algo.evolve(pop);
  return pop.champion_f()[0];
}
