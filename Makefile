# epc: the two quick-start commands (`make demo`, `make test`) and the developer targets.
# Every target first installs missing Debian packages (idempotent; quick when all are present).

JOBS ?= 2
# Debian's interpreter, which has python3-matplotlib (a pyenv shim may shadow it on PATH).
PYTHON ?= /usr/bin/python3
RELEASE_DIR := build/release
SANITIZE_DIR ?= build/clang-sanitize
TSAN_DIR ?= build/tsan
# Debian's clang (scripts/install_deps.sh): the sanitizer builds and the fuzz targets.
CLANG_CXX ?= clang++-14
CLANG_CC ?= clang-14
CMAKE_FLAGS ?=
# Debian's ccache, when present, caches compilations across build folders and clones: paths are
# made relative to the checkout, so a fresh clone elsewhere (CI) reuses this machine's objects.
CCACHE := $(shell command -v ccache 2>/dev/null)
ifneq ($(CCACHE),)
LAUNCHER_FLAGS := -DCMAKE_CXX_COMPILER_LAUNCHER=$(CCACHE) -DCMAKE_C_COMPILER_LAUNCHER=$(CCACHE)
export CCACHE_BASEDIR := $(CURDIR)
export CCACHE_NOHASHDIR := 1
export CCACHE_MAXSIZE ?= 5G
endif

.PHONY: all deps build python demo test test-sanitize test-tsan fuzz bench ros-jitter install format clean

all: build

deps:
	@bash scripts/install_deps.sh

$(RELEASE_DIR)/CMakeCache.txt: | deps
	cmake -S . -B $(RELEASE_DIR) -DCMAKE_BUILD_TYPE=Release -DEPC_PYTHON=$(PYTHON) $(LAUNCHER_FLAGS) \
	  $(CMAKE_FLAGS)

build: deps $(RELEASE_DIR)/CMakeCache.txt
	cmake --build $(RELEASE_DIR) -j $(JOBS)

# The Python module epc (python/), importable with PYTHONPATH=$(RELEASE_DIR)/python.
python: deps $(RELEASE_DIR)/CMakeCache.txt
	cmake --build $(RELEASE_DIR) -j $(JOBS) --target python

# The flagship scenario with the best controller that exists.
DEMO_SCENARIO ?= ch4_ellipse_torque_region

# Builds only what the demo needs (the library and the epc tool); `make test` builds the rest.
demo: deps $(RELEASE_DIR)/CMakeCache.txt
	@echo "epc demo: building the library and the epc tool (not the tests; make test builds those)"
	cmake --build $(RELEASE_DIR) -j $(JOBS) --target epc_cli
	@echo "epc demo: flying $(DEMO_SCENARIO) (writes out/demo/summary.json and log.csv)"
	$(RELEASE_DIR)/bin/epc run $(DEMO_SCENARIO) --out out/demo
	@echo "epc demo: drawing the plots into out/demo/"
	$(PYTHON) scripts/plot_run.py out/demo
	@echo "epc demo: done; open out/demo/*.png"

test: build
	cd $(RELEASE_DIR) && ctest --output-on-failure -j $(JOBS)

# Clang ASan + UBSan, every report fatal; the same build holds the fuzz targets (EPC_BUILD_FUZZ:
# libFuzzer's coverage instrumentation, which the tests ignore), so `make fuzz` reuses its library.
$(SANITIZE_DIR)/CMakeCache.txt: | deps
	cmake -S . -B $(SANITIZE_DIR) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=$(CLANG_CXX) -DCMAKE_C_COMPILER=$(CLANG_CC) \
	  -DEPC_SANITIZE=ON -DEPC_BUILD_FUZZ=ON $(LAUNCHER_FLAGS) \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO='-O1 -g1' -DEPC_BUILD_BENCH=OFF -DEPC_BUILD_PYTHON=OFF \
	  $(CMAKE_FLAGS)

# -O1 -g1: line tables for the reports, a third of the build time of -O2 -g; assertions stay on.
# The allocation-counting tests interpose malloc, which the sanitizers own; they run in `make test`.
test-sanitize: deps $(SANITIZE_DIR)/CMakeCache.txt
	cmake --build $(SANITIZE_DIR) -j $(JOBS)
	cd $(SANITIZE_DIR) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure -j $(JOBS) -E '^install\.|NoMalloc\.'

# ThreadSanitizer on the tests of the threaded background worker: only the EPC and NPE test
# binaries are built, on a library without the folders they do not use (runner, traj, estimation,
# localization).
TSAN_TESTS := epc_epc_tests epc_npe_tests
$(TSAN_DIR)/CMakeCache.txt: | deps
	cmake -S . -B $(TSAN_DIR) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=$(CLANG_CXX) -DCMAKE_C_COMPILER=$(CLANG_CC) \
	  -DEPC_TSAN=ON $(LAUNCHER_FLAGS) -DCMAKE_CXX_FLAGS_RELWITHDEBINFO='-O1 -g1' \
	  -DEPC_BUILD_BENCH=OFF -DEPC_BUILD_APPS=OFF -DEPC_BUILD_PYTHON=OFF \
	  '-DEPC_LIBRARY_EXCLUDE=runner;traj;estimation;localization' \
	  $(CMAKE_FLAGS)

# Left out: the allocation-counting tests and the KKT query's (single-threaded, the slowest).
test-tsan: deps $(TSAN_DIR)/CMakeCache.txt
	cmake --build $(TSAN_DIR) -j $(JOBS) --target $(TSAN_TESTS)
	@status=0; for t in $(TSAN_TESTS); do \
	  echo "tsan: $$t"; \
	  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
	    $(TSAN_DIR)/bin/$$t --gtest_filter='-*NoMalloc*:KktQueryTest.*' --gtest_brief=1 \
	    || status=1; \
	done; exit $$status

# libFuzzer: each target of fuzz/ for FUZZ_SECONDS from its seeds in fuzz/corpus/<target>/, JOBS
# at a time (scripts/run_fuzzers.sh). A crash, leak, UB report, input slower than FUZZ_TIMEOUT s
# or allocation past FUZZ_RSS_MB fails it; the input is kept in $(SANITIZE_DIR)/fuzz_out/.
FUZZ_TARGETS := scenario epc_database npe_table learner_model qp_sequence explicit_database replay_file
FUZZ_SECONDS ?= 60
export FUZZ_TIMEOUT ?= 120
export FUZZ_RSS_MB ?= 2048
fuzz: deps $(SANITIZE_DIR)/CMakeCache.txt
	cmake --build $(SANITIZE_DIR) -j $(JOBS) --target $(addprefix fuzz_,$(FUZZ_TARGETS))
	bash scripts/run_fuzzers.sh $(SANITIZE_DIR) $(FUZZ_SECONDS) $(JOBS) $(FUZZ_TARGETS)

bench: build
	$(RELEASE_DIR)/bin/epc_bench --benchmark_out=$(RELEASE_DIR)/bench.json --benchmark_out_format=json

# The ROS nodes' 200 Hz loop, measured (not asserted): each vehicle's closed-loop flight over a
# real roscore on loopback (the ros.* tests' flights), then the controller tick's period and the
# estimate-to-command latency (median, p99) from their figures.json.
ROS_FIGURES := $(RELEASE_DIR)/ros_test/figures.json $(RELEASE_DIR)/ros_test/ground_robot/figures.json
ros-jitter: build
	ctest --test-dir $(RELEASE_DIR) -R 'ros\.(ClosedLoopAgainstEpcRun|GroundRobotClosedLoopAgainstEpcRun)' --output-on-failure
	$(PYTHON) scripts/print_ros_jitter.py $(ROS_FIGURES)

# Builds only what is installed (the library, the epc tool, the Python module; not the tests),
# then installs it with share/epc (scenarios, plotting scripts, the microcontroller runtime).
install: deps $(RELEASE_DIR)/CMakeCache.txt
	cmake --build $(RELEASE_DIR) -j $(JOBS) --target epc_installed
	cmake --install $(RELEASE_DIR) $(if $(PREFIX),--prefix $(PREFIX),)

format:
	clang-format -i $$(git ls-files '*.hpp' '*.cpp')

clean:
	rm -rf build out
