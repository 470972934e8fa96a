# Thin wrapper over CMake/CTest. Every target installs missing Debian
# packages first (scripts/deps.sh), then builds incrementally.
BUILD      ?= build
JOBS       ?= $(shell nproc 2>/dev/null || echo 2)
# WERROR=ON (set by .ci/run): warnings fail the release build. Read when a
# build directory is first configured. Not the sanitizer build: with ASan at
# -O2, GCC 12 reports -Wmaybe-uninitialized false positives inside Boost
# headers (boost::optional in property_tree).
WERROR     ?= OFF
GENERATOR  := $(shell command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles")

.PHONY: all deps configure build python test test-fast test-sanitize run bench bench-wp studies clean format format-check test-tsan test-slurm

all: build

deps:
	@./scripts/deps.sh

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) -G "$(GENERATOR)" -DCMAKE_BUILD_TYPE=Release -DSLIPBENCH_WERROR=$(WERROR)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j $(JOBS)

# The Python module (built by `build` into $(BUILD)/python): checks that it
# imports with Debian's python3, as README "From Python" uses it.
python: build
	@PYTHONPATH=$(BUILD)/python /usr/bin/python3 -c 'import slipbench; print("slipbench", slipbench.__version__, "importable from $(BUILD)/python")'

test: build python
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

# The unit tier only (ctest label `unit`): seconds, for the edit-build loop.
test-fast: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) -L unit

# The whole suite under AddressSanitizer (leaks included) and UBSan, in its
# own build directory; not the README commands and the quick studies (their
# binary is covered by the other tests, and the studies' simulations under
# ASan took 6-13 minutes of CI's 30).
test-sanitize: deps
	cmake -S . -B build-sanitize -G "$(GENERATOR)" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSLIPBENCH_SANITIZE=ON
	cmake --build build-sanitize -j $(JOBS)
	cd build-sanitize && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j $(JOBS) -LE 'readme|studies'

# ThreadSanitizer over the tests that drive the TBB pool, the journal's
# writer thread and the engine's queue (the runner, journal and engine tests,
# through the binary, which is built with TSan too). libtbb is not
# instrumented: src/run/tasks.hpp and tests/tsan.supp say how its hand-offs
# are stated. Reports of every process go to build-tsan/tsan-report.*; any
# report fails the target, even one from a child a test expected to fail.
TSAN_TESTS := tasks_test runner_test falsify_test estimate_test
test-tsan: deps
	cmake -S . -B build-tsan -G "$(GENERATOR)" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSLIPBENCH_TSAN=ON
	cmake --build build-tsan -j $(JOBS) --target slipbench $(TSAN_TESTS)
	rm -f build-tsan/tsan-report.*
	cd build-tsan && TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:suppressions=$(CURDIR)/tests/tsan.supp:log_path=$(CURDIR)/build-tsan/tsan-report ctest --output-on-failure -j $(JOBS) -R '^($(subst $(eval) ,|,$(TSAN_TESTS)))$$'
	@if ls build-tsan/tsan-report.* >/dev/null 2>&1; then cat build-tsan/tsan-report.*; echo "test-tsan: ThreadSanitizer reports above"; exit 1; fi

# studies/slurm/job_array.sh on a real single-node SLURM started here on
# localhost (slurm-wlm and munge, installed by `scripts/deps.sh slurm`): the
# README's job array, a requeue mid-run and a failing merge, the merged file
# compared bit for bit with an unsharded run; falsify and estimate over 2
# worker steps (studies/slurm/workers.sh), one killed mid-batch, each file
# compared with a single process's (tests/slurm/test_slurm.sh).
# Root only: it starts munged, slurmctld and slurmd (its own directory,
# ports and key) and stops them by PID on every exit path. Not in `make test`.
test-slurm: build
	@./scripts/deps.sh slurm
	tests/slurm/test_slurm.sh $(BUILD)

# Exit status 1 of `slipbench run` means "some runs are not ok": a result of
# the study, not a failure of make.
run: build python
	@mkdir -p results
	$(BUILD)/slipbench run --force --out results/default.h5 || [ $$? -eq 1 ]

# BENCH_ARGS: .ci/run shortens the micro-benchmarks' minimum time (CI only
# checks that the suite and its table run; its timings are not kept).
bench: build
	$(BUILD)/slipbench_bench $(BENCH_ARGS) --benchmark_out=$(BUILD)/bench.json --benchmark_out_format=json
	/usr/bin/python3 scripts/bench_table.py $(BUILD)/bench.json

# The work-precision diagram (benchmarks/README.md "Work-precision", issue
# 26): build/slipbench_wp's sweep (about 2 minutes on 2 cores), then the
# figure benchmarks/work_precision.png and the tables. Not in .ci/run (CI's
# budget); its peers' test (peers_test) is in `make test`. WP_ARGS: extra
# Google Benchmark flags, e.g. --benchmark_filter=wp/rhombus.
bench-wp: build
	$(BUILD)/slipbench_wp $(WP_ARGS) --benchmark_out=$(BUILD)/wp.json --benchmark_out_format=json
	/usr/bin/python3 scripts/wp_diagram.py $(BUILD)/wp.json benchmarks

# Runs the studies and regenerates docs/RESULTS.md and docs/figures/.
# STUDIES_ARGS: .ci/run passes the quick form into the build directory (the
# full one takes minutes of CI's budget; docs/RESULTS.md is regenerated by
# hand with plain `make studies`).
studies: build
	SLIPBENCH=$(BUILD)/slipbench scripts/make_studies.sh $(STUDIES_ARGS)

format:
	clang-format -i $$(git ls-files '*.hpp' '*.cpp')

# Fails if any tracked C++ file is not clang-formatted (.clang-format).
format-check: deps
	clang-format --dry-run --Werror $$(git ls-files '*.hpp' '*.cpp')

clean:
	rm -rf $(BUILD) build-sanitize build-tsan
