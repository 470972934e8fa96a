# Thin wrapper over CMake/CTest. Every target installs missing Debian
# packages first (scripts/deps.sh), then builds incrementally.
BUILD      ?= build
JOBS       ?= $(shell nproc 2>/dev/null || echo 2)
# WERROR=ON (set by .ci/run): warnings fail the build. Read when a build
# directory is first configured.
WERROR     ?= OFF
GENERATOR  := $(shell command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles")

.PHONY: all deps configure build python test test-fast test-sanitize run bench studies clean format format-check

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
	cmake -S . -B build-sanitize -G "$(GENERATOR)" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSLIPBENCH_SANITIZE=ON -DSLIPBENCH_WERROR=$(WERROR)
	cmake --build build-sanitize -j $(JOBS)
	cd build-sanitize && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j $(JOBS) -LE 'readme|studies'

# Exit status 1 of `slipbench run` means "some runs are not ok": a result of
# the study, not a failure of make.
run: build python
	@mkdir -p results
	$(BUILD)/slipbench run --force --out results/default.h5 || [ $$? -eq 1 ]

bench: build
	$(BUILD)/slipbench_bench --benchmark_out=$(BUILD)/bench.json --benchmark_out_format=json
	/usr/bin/python3 scripts/bench_table.py $(BUILD)/bench.json

# Runs the studies and regenerates docs/RESULTS.md and docs/figures/.
studies: build
	scripts/make_studies.sh

format:
	clang-format -i $$(git ls-files '*.hpp' '*.cpp')

# Fails if any tracked C++ file is not clang-formatted (.clang-format).
format-check: deps
	clang-format --dry-run --Werror $$(git ls-files '*.hpp' '*.cpp')

clean:
	rm -rf $(BUILD) build-sanitize
