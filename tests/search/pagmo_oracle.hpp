// pagmo2's cmaes as the test oracle of search/cmaes.hpp.
#pragma once

#include <functional>
#include <vector>

/// Best value pagmo2's cmaes finds for f on [0, 1]^n within about `budget`
/// evaluations: population 4 + ⌊3 ln n⌋, budget / population − 1
/// generations, σ0 = 0.3, bounds forced, no restarts.
double pagmo_cmaes_best(const std::function<double(const std::vector<double>&)>& f, int n,
                        long budget, unsigned seed);
